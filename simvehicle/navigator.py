"""The navigator's flights besides the mission, as PX4 flies them for a multicopter: Return (RTL: climb, return,
descend, loiter, land; `src/modules/navigator/rtl_direct.cpp`), Go to / reposition (a HOLD that flies to a
point, DO_REPOSITION) and Orbit (DO_ORBIT, PX4's FlightTaskOrbit). Pure: each step takes `now` and the position
and returns the `Guidance` that the vehicle's position controller tracks, as the mission does.

Return goes to the vehicle's own home (where it booted: its spawn point), never to a shared point, so that a
swarm returning at once fans out to the places it started from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .guidance import Guidance, Speeds, advance_reference

ORBIT_RADIUS_MIN_M, ORBIT_RADIUS_MAX_M = 1.0, 1000.0  # FlightTaskOrbit's bounds
ORBIT_DEFAULT_SPEED_MPS = 1.0
ORBIT_APPROACH_MPS = 1.0  # how fast the reference moves out (or in) to the circle
RETURN_ARRIVAL_M = (0.5, 0.3)  # a Return's phase ends with the vehicle this close (horizontal, vertical) to its goal


@dataclass(frozen=True, kw_only=True)
class ReturnParams:
    return_alt_m: float  # RTL_RETURN_ALT, above home
    descend_alt_m: float  # RTL_DESCEND_ALT, above home
    land_delay_s: float  # RTL_LAND_DELAY: 0 land at once, < 0 loiter there for ever
    cone_half_angle_deg: float  # RTL_CONE_ANG: 0 always climb to RTL_RETURN_ALT


class ReturnPhase(Enum):
    CLIMB = "climb"
    RETURN = "return"
    DESCEND = "descend"
    LOITER = "loiter"
    LAND = "land"


def return_altitude(p: np.ndarray, home: np.ndarray, rp: ReturnParams) -> float:
    """The altitude (ENU z) Return climbs to: RTL_RETURN_ALT above home, lowered inside the cone of RTL_CONE_ANG
    around home (never below RTL_DESCEND_ALT), and never below where the vehicle already is."""
    alt = rp.return_alt_m
    if 0 < rp.cone_half_angle_deg < 90:
        dist = math.hypot(p[0] - home[0], p[1] - home[1])
        alt = min(alt, max(rp.descend_alt_m, dist / math.tan(math.radians(rp.cone_half_angle_deg))))
    return max(float(p[2]), float(home[2]) + alt)


@dataclass(kw_only=True)
class ReturnToLaunch:
    """One Return, started where the vehicle is (`start`), stepped by `guide`; `landing` once it lands."""

    home: np.ndarray
    params: ReturnParams
    phase: ReturnPhase = ReturnPhase.CLIMB
    _ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _goal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _t: float | None = None
    _loiter_since: float | None = None

    def __post_init__(self) -> None:
        self.home = np.asarray(self.home, dtype=float)

    @property
    def landing(self) -> bool:
        return self.phase == ReturnPhase.LAND

    def start(self, p: np.ndarray) -> None:
        self._ref, self._t, self._loiter_since = np.array(p, dtype=float), None, None
        self._set(ReturnPhase.CLIMB)

    def _set(self, phase: ReturnPhase) -> None:
        self.phase = phase
        h, ref = self.home, self._ref
        if phase == ReturnPhase.CLIMB:
            self._goal = np.array([ref[0], ref[1], return_altitude(ref, h, self.params)])
        elif phase == ReturnPhase.RETURN:
            self._goal = np.array([h[0], h[1], ref[2]])
        elif phase == ReturnPhase.DESCEND:
            self._goal = np.array([h[0], h[1], min(ref[2], h[2] + self.params.descend_alt_m)])
        else:
            self._goal = ref.copy()

    def guide(self, now: float, p: np.ndarray, speeds: Speeds) -> Guidance:
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        self._ref, v = advance_reference(self._ref, self._goal, dt, speeds.cruise_mps, speeds.climb_mps,
                                         speeds.descent_mps)
        err = np.asarray(p, dtype=float) - self._goal
        arrived = bool(np.all(self._ref == self._goal)) and math.hypot(err[0], err[1]) <= RETURN_ARRIVAL_M[0] \
            and abs(err[2]) <= RETURN_ARRIVAL_M[1]
        if arrived and self.phase in (ReturnPhase.CLIMB, ReturnPhase.RETURN, ReturnPhase.DESCEND):
            self._set({ReturnPhase.CLIMB: ReturnPhase.RETURN, ReturnPhase.RETURN: ReturnPhase.DESCEND,
                       ReturnPhase.DESCEND: ReturnPhase.LOITER}[self.phase])
        if self.phase == ReturnPhase.LOITER:
            if self._loiter_since is None:
                self._loiter_since = now
            delay = self.params.land_delay_s
            if delay >= 0 and now - self._loiter_since >= delay:
                self._set(ReturnPhase.LAND)
        return Guidance(self._ref.copy(), v, None)


@dataclass(kw_only=True)
class GoTo:
    """DO_REPOSITION: a HOLD whose reference flies to `goal` at `speed_mps` (<= 0: the cruise speed)."""

    goal: np.ndarray
    speed_mps: float
    yaw_rad: float | None
    _ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _t: float | None = None

    def start(self, p: np.ndarray) -> None:
        self._ref, self._t = np.array(p, dtype=float), None

    def guide(self, now: float, speeds: Speeds) -> Guidance:
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        horiz = self.speed_mps if self.speed_mps > 0 else speeds.cruise_mps
        self._ref, v = advance_reference(self._ref, self.goal, dt, horiz, speeds.climb_mps, speeds.descent_mps)
        return Guidance(self._ref.copy(), v, self.yaw_rad)


@dataclass(kw_only=True)
class Brake:
    """Entering HOLD while moving, as PX4's Loiter does: the reference decelerates along the way it was going at
    `decel_mps2` (MPC_ACC_HOR) to the stopping point and holds there, so the vehicle does not swing back."""

    velocity_mps: np.ndarray  # horizontal, at entry
    decel_mps2: float
    _p0: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _t0: float | None = None

    def start(self, p: np.ndarray) -> None:
        self._p0, self._t0 = np.array(p, dtype=float), None

    def guide(self, now: float, speeds: Speeds) -> Guidance:
        if self._t0 is None:
            self._t0 = now
        v0 = np.array([self.velocity_mps[0], self.velocity_mps[1], 0.0])
        speed = float(np.linalg.norm(v0))
        if speed < 1e-9:
            return Guidance(self._p0.copy(), np.zeros(3), None)
        u, t_stop = v0 / speed, speed / self.decel_mps2
        t = min(now - self._t0, t_stop)
        travelled = speed * t - 0.5 * self.decel_mps2 * t * t
        return Guidance(self._p0 + u * travelled, u * (speed - self.decel_mps2 * t), None)


def _approach(value: float, target: float, up_rate: float, down_rate: float, dt: float) -> tuple[float, float]:
    """(value moved toward target by dt at up_rate or down_rate, its rate of change): one axis of
    `guidance.advance_reference`."""
    gap = target - value
    rate = up_rate if gap > 0 else down_rate
    step = min(abs(gap), rate * dt)
    return value + math.copysign(step, gap), (math.copysign(rate, gap) if abs(gap) > step else 0.0)


class OrbitYaw(Enum):
    """DO_ORBIT param3 (ORBIT_YAW_BEHAVIOUR)."""

    FRONT_TO_CENTER = 0
    HOLD_INITIAL = 1
    UNCONTROLLED = 2
    FRONT_TANGENT = 3
    RC_CONTROLLED = 4


@dataclass(kw_only=True)
class Orbit:
    """DO_ORBIT: circle `center` (ENU; its z the altitude) at |radius_m| (> 0 clockwise seen from above), at
    `speed_mps` along the circle; the reference first moves out (or in) to the circle."""

    center: np.ndarray
    radius_m: float
    speed_mps: float
    yaw: OrbitYaw = OrbitYaw.FRONT_TO_CENTER
    _angle: float = 0.0
    _r: float = 0.0
    _z: float = 0.0
    _yaw0: float = 0.0
    _t: float | None = None

    def start(self, p: np.ndarray, yaw_rad: float) -> None:
        dx, dy = p[0] - self.center[0], p[1] - self.center[1]
        self._angle, self._r, self._z = math.atan2(dy, dx), math.hypot(dx, dy), float(p[2])
        self._yaw0, self._t = yaw_rad, None

    def guide(self, now: float, speeds: Speeds) -> Guidance:
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        radius = abs(self.radius_m)
        self._r, v_r = _approach(self._r, radius, ORBIT_APPROACH_MPS, ORBIT_APPROACH_MPS, dt)
        self._z, v_z = _approach(self._z, float(self.center[2]), speeds.climb_mps, speeds.descent_mps, dt)
        direction = -1.0 if self.radius_m > 0 else 1.0  # clockwise from above = the ENU angle decreasing
        omega = direction * self.speed_mps / max(self._r, ORBIT_RADIUS_MIN_M)
        self._angle += omega * dt
        c, s = math.cos(self._angle), math.sin(self._angle)
        p_ref = np.array([self.center[0] + self._r * c, self.center[1] + self._r * s, self._z])
        v_ref = np.array([v_r * c - omega * self._r * s, v_r * s + omega * self._r * c, v_z])
        if self.yaw == OrbitYaw.FRONT_TO_CENTER:
            yaw: float | None = math.atan2(-s, -c)
        elif self.yaw == OrbitYaw.FRONT_TANGENT:
            yaw = math.atan2(v_ref[1], v_ref[0]) if abs(omega) > 0 else None
        else:
            yaw = self._yaw0
        return Guidance(p_ref, v_ref, yaw)
