"""Physical bounds of what reaches a controller over the bus: positions inside the swarm's arena (every
agent's geofence, with a margin), speeds and accelerations no quadrotor of this swarm reaches. A sample
outside is dropped and counted at decoding (never clamped into a setpoint): a finite 1e308 is as wrong
as a NaN."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.scenario.model import Scenario

from .messages import Estimate, LeaderState, MessageError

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

    def _check(self, what: str, p: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        # on plain floats: this runs for every sample, in Zenoh's callback thread
        if any(not lo <= x <= hi for x, (lo, hi) in zip(p.tolist(), self._box)):  # type: ignore[attr-defined]
            raise MessageError(f"{what}: position {np.round(p, 1).tolist()} outside the arena "
                               f"{self.lo.tolist()}..{self.hi.tolist()}")
        speed = math.sqrt(sum(x * x for x in v.tolist()))
        if speed > self.max_speed_mps:
            raise MessageError(f"{what}: speed {speed:.3g} m/s above {self.max_speed_mps:g} m/s")
        accel = math.sqrt(sum(x * x for x in a.tolist()))
        if accel > self.max_accel_mps2:
            raise MessageError(f"{what}: acceleration {accel:.3g} m/s^2 above {self.max_accel_mps2:g} m/s^2")

    def estimate(self, payload: bytes) -> Estimate:
        est = Estimate.decode(payload)
        self._check("estimate", est.p_hat - est.offset, est.v_hat, est.a_hat)  # the estimated leader position
        return est

    def leader(self, payload: bytes) -> LeaderState:
        ls = LeaderState.decode(payload)
        self._check("leader state", ls.p, ls.v, ls.u)
        return ls


def bounds_for(scenario: Scenario) -> Bounds:
    lo = np.min([a.safety.geofence_min_m for a in scenario.agents], axis=0) - ARENA_MARGIN_M
    hi = np.max([a.safety.geofence_max_m for a in scenario.agents], axis=0) + ARENA_MARGIN_M
    speed = SPEED_FACTOR * max(a.safety.max_speed_mps for a in scenario.agents)
    return Bounds(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float), speed)
