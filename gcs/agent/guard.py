"""The last check before every SET_ATTITUDE_TARGET: a finite attitude that makes a unit quaternion and a
thrust in [0, 1]. A setpoint that fails is never sent: the last good one is repeated in its place, and if
bad ones persist the agent commands HOLD. Pure: `now` comes in."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from gcs.control.frames import euler_to_quat
from gcs.scenario.model import MAX_YAW_DEG

HOLD_AFTER_S = 0.2  # bad setpoints for this long: the vehicle is switched to HOLD
UNIT_TOL = 1e-6


MAX_TILT_AXIS_RAD = math.pi / 2  # eq. 19 never asks for more roll or pitch than this
MAX_YAW_RAD = math.radians(MAX_YAW_DEG)


def attitude_quat(eta_d: np.ndarray, thrust: float) -> np.ndarray | None:
    """The unit quaternion (w, x, y, z, ENU/FLU) of a valid setpoint, None for an invalid one. Checked on floats
    (every setpoint); the quaternion is what the client sends, so it is computed once."""
    phi, theta, psi = eta_d.tolist()
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi) and math.isfinite(thrust)
            and 0.0 <= thrust <= 1.0):
        return None
    if abs(phi) > MAX_TILT_AXIS_RAD or abs(theta) > MAX_TILT_AXIS_RAD or abs(psi) > MAX_YAW_RAD:
        return None
    q = euler_to_quat(eta_d)
    w, x, y, z = q.tolist()
    return q if abs(math.sqrt(w * w + x * x + y * y + z * z) - 1.0) < UNIT_TOL else None


class Checked(NamedTuple):
    eta_d: np.ndarray  # what to send: this setpoint if good, else the last good one (or the fallback)
    thrust: float
    q: np.ndarray  # eta_d as a unit quaternion (w, x, y, z, ENU/FLU)
    bad_s: float  # for how long setpoints have been bad (0: this one is good)


@dataclass
class SetpointGuard:
    fallback: tuple[np.ndarray, float]  # sent before any good setpoint exists (level, minimum thrust)
    refused: int = 0
    _good: Checked | None = None
    _bad_since: float | None = None
    history: list[float] = field(default_factory=list)  # when each bad episode began

    def __post_init__(self) -> None:
        eta, thrust = self.fallback
        q = attitude_quat(np.asarray(eta, dtype=float), thrust)
        if q is None:
            raise ValueError(f"the fallback setpoint {eta!r}, {thrust!r} is not a valid one")
        self._fallback = Checked(np.asarray(eta, dtype=float), float(thrust), q, 0.0)

    def check(self, now: float, eta_d: np.ndarray, thrust: float) -> Checked:
        eta_d = np.asarray(eta_d, dtype=float)
        q = attitude_quat(eta_d, thrust)
        if q is not None:
            self._good, self._bad_since = Checked(eta_d.copy(), float(thrust), q, 0.0), None
            return self._good
        self.refused += 1
        if self._bad_since is None:
            self._bad_since = now
            self.history.append(now)
        return (self._good or self._fallback)._replace(bad_s=now - self._bad_since)
