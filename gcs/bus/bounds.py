"""Physical bounds of what reaches a controller over the bus: positions inside the swarm's arena (every
agent's geofence, with a margin), speeds and accelerations no quadrotor of this swarm reaches. A sample
outside is dropped and counted at decoding (never clamped into a setpoint): a finite 1e308 is as wrong
as a NaN."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gcs.scenario.model import Scenario

from .messages import (ESTIMATE_A, ESTIMATE_F, ESTIMATE_P, ESTIMATE_V, LEADER_P, LEADER_U, LEADER_V, Estimate,
                       LeaderState, MessageError)

ARENA_MARGIN_M = 50.0  # an estimate may lie this far outside every geofence (the leader's slot, a big offset)
SPEED_FACTOR = 3.0  # of the largest safety max_speed_mps
MAX_ACCEL_MPS2 = 50.0  # ~5 g: far beyond what the position loop commands (tilt and thrust limited)


@dataclass(frozen=True)
class Bounds:
    lo: np.ndarray  # (3,) arena corner, world ENU (m)
    hi: np.ndarray
    max_speed_mps: float
    max_accel_mps2: float = MAX_ACCEL_MPS2

    def __post_init__(self) -> None:
        object.__setattr__(self, "_box", tuple(zip(np.asarray(self.lo, float).tolist(), np.asarray(self.hi, float).tolist())))

    def _check(self, what: str, p: Sequence[float], v: Sequence[float], a: Sequence[float]) -> None:
        # on the wire's floats: this runs for every sample, in Zenoh's callback thread
        if any(not lo <= x <= hi for x, (lo, hi) in zip(p, self._box)):  # type: ignore[attr-defined]
            raise MessageError(f"{what}: position {[round(x, 1) for x in p]} outside the arena "
                               f"{self.lo.tolist()}..{self.hi.tolist()}")
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if speed > self.max_speed_mps:
            raise MessageError(f"{what}: speed {speed:.3g} m/s above {self.max_speed_mps:g} m/s")
        accel = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
        if accel > self.max_accel_mps2:
            raise MessageError(f"{what}: acceleration {accel:.3g} m/s^2 above {self.max_accel_mps2:g} m/s^2")

    def estimate(self, payload: bytes) -> Estimate:
        head, x = Estimate.checked(payload)
        leader_p = [p - f for p, f in zip(x[ESTIMATE_P], x[ESTIMATE_F])]  # the estimated leader position
        self._check("estimate", leader_p, x[ESTIMATE_V], x[ESTIMATE_A])
        return Estimate.of(head, x)

    def leader(self, payload: bytes) -> LeaderState:
        head, x = LeaderState.checked(payload)
        self._check("leader state", x[LEADER_P], x[LEADER_V], x[LEADER_U])
        return LeaderState.of(head, x)


def bounds_for(scenario: Scenario) -> Bounds:
    lo = np.min([a.safety.geofence_min_m for a in scenario.agents], axis=0) - ARENA_MARGIN_M
    hi = np.max([a.safety.geofence_max_m for a in scenario.agents], axis=0) + ARENA_MARGIN_M
    speed = SPEED_FACTOR * max(a.safety.max_speed_mps for a in scenario.agents)
    return Bounds(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), speed)
