"""The last check before every SET_ATTITUDE_TARGET: a finite attitude that makes a unit quaternion and a
thrust in [0, 1]. A setpoint that fails is never sent: the last good one is repeated in its place, and if
bad ones persist the agent commands HOLD. Pure: `now` comes in."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.control.frames import euler_to_quat

HOLD_AFTER_S = 0.2  # bad setpoints for this long: the vehicle is switched to HOLD
UNIT_TOL = 1e-6


MAX_TILT_AXIS_RAD = math.pi / 2  # eq. 19 never asks for more roll or pitch than this
MAX_YAW_RAD = 2 * math.pi


def valid(eta_d: np.ndarray, thrust: float) -> bool:
    """Checked on floats (every setpoint)."""
    phi, theta, psi = (float(x) for x in eta_d)
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi) and math.isfinite(thrust)
            and 0.0 <= thrust <= 1.0):
        return False
    if abs(phi) > MAX_TILT_AXIS_RAD or abs(theta) > MAX_TILT_AXIS_RAD or abs(psi) > MAX_YAW_RAD:
        return False
    return abs(math.sqrt(sum(x * x for x in euler_to_quat(eta_d).tolist())) - 1.0) < UNIT_TOL


@dataclass
class SetpointGuard:
    fallback: tuple[np.ndarray, float]  # sent before any good setpoint exists (level, minimum thrust)
    refused: int = 0
    _good: tuple[np.ndarray, float] | None = None
    _bad_since: float | None = None
    history: list[float] = field(default_factory=list)  # when each bad episode began

    def check(self, now: float, eta_d: np.ndarray, thrust: float) -> tuple[np.ndarray, float, float]:
        """(what to send, for how long setpoints have been bad: 0 if this one is good)."""
        if valid(eta_d, thrust):
            self._good, self._bad_since = (np.array(eta_d, dtype=float), float(thrust)), None
            return self._good[0], self._good[1], 0.0
        self.refused += 1
        if self._bad_since is None:
            self._bad_since = now
            self.history.append(now)
        eta, thr = self._good or self.fallback
        return eta, thr, now - self._bad_since
