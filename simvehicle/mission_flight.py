"""Flying the stored mission in MISSION mode, as PX4's navigator flies a simple waypoint mission: take off to
MIS_TAKEOFF_ALT if started on the ground, then each NAV_WAYPOINT in turn at MPC_XY_CRUISE (or the last
DO_CHANGE_SPEED), reached inside its acceptance radius (param2, else NAV_ACC_RAD) and NAV_MC_ALT_RAD, held for
its hold time (param1); MISSION_ITEM_REACHED for each; after the last, hold there (mission complete). Pure.

The guidance is a reference point moving toward the waypoint at the allowed speed; the vehicle's own
position controller (`autopilot.position_command`, the one HOLD and LAND use) tracks it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.control.frames import geodetic_to_enu_offset
from gcs.mavlink.px4 import mavlink2

from .guidance import Guidance, advance_reference
from .mission import RELATIVE_FRAMES, SPEED_UNCHANGED, MissionStore
from .telemetry import UINT16_MAX, MissionStatus

M = mavlink2
NO_LEG = -1


@dataclass(frozen=True)
class Leg:
    seq: int  # the NAV_WAYPOINT's sequence number
    p_enu_m: np.ndarray  # world ENU
    hold_s: float
    radius_m: float  # NaN or 0: NAV_ACC_RAD
    speed_mps: float  # NaN: MPC_XY_CRUISE
    yaw_enu_rad: float  # NaN: keep the heading


@dataclass(frozen=True)
class Geo:
    """The world ENU origin (the scenario's home) and the vehicle's home altitude (relative frames)."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float
    home_alt_m: float


def legs_of(store: MissionStore, geo: Geo) -> list[Leg]:
    """The waypoints in the world frame, each with the speed set by the DO_CHANGE_SPEED before it."""
    out, speed = [], math.nan
    for it in store.items:
        p1, p2, _p3, p4 = it.params
        if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
            speed = speed if p2 == SPEED_UNCHANGED else p2
            continue
        alt = geo.home_alt_m + it.z if it.frame in RELATIVE_FRAMES else it.z
        p = geodetic_to_enu_offset(it.x / 1e7, it.y / 1e7, alt, geo.lat0_deg, geo.lon0_deg, geo.alt0_m)
        yaw = math.pi / 2 - math.radians(p4) if math.isfinite(p4) else math.nan  # NED heading -> ENU yaw
        out.append(Leg(seq=it.seq, p_enu_m=p, hold_s=p1, radius_m=p2, speed_mps=speed, yaw_enu_rad=yaw))
    return out


@dataclass
class MissionRunner:
    """Progress through the mission; `reached` collects the MISSION_ITEM_REACHED sequence numbers to send."""

    store: MissionStore
    geo: Geo
    reached: list[int] = field(default_factory=list)
    started: bool = False
    complete: bool = False
    _legs: list[Leg] = field(default_factory=list)
    _leg: int = NO_LEG  # index into _legs; NO_LEG while taking off
    _next_leg: int = 0  # the leg after the takeoff
    _version: int = -1
    _ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _goal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _t: float | None = None
    _arrived_at: float | None = None
    _yaw: float | None = None

    @property
    def ready(self) -> bool:
        return any(it.command == M.MAV_CMD_NAV_WAYPOINT for it in self.store.items)

    def start(self, p_enu: np.ndarray, on_ground: bool, takeoff_alt_m: float) -> None:
        """Enter MISSION at p_enu: from the store's current item, taking off first if on the ground."""
        self._legs, self._version = legs_of(self.store, self.geo), self.store.version
        self._ref, self._t, self._arrived_at, self.complete, self.started = np.array(p_enu, float), None, None, False, True
        first = next((k for k, leg in enumerate(self._legs) if leg.seq >= self.store.current), 0)
        if on_ground:
            self._leg, self._next_leg = NO_LEG, first
            self._goal = self._ref + np.array([0.0, 0.0, max(takeoff_alt_m, 0.0)])
        else:
            self._select(first)

    def _select(self, k: int) -> None:
        self._leg, self._arrived_at = k, None
        leg = self._legs[k]
        self._goal = leg.p_enu_m
        self.store.current = leg.seq
        if math.isfinite(leg.yaw_enu_rad):
            self._yaw = leg.yaw_enu_rad

    def guide(self, now: float, p_enu: np.ndarray, cruise_mps: float, climb_mps: float, descent_mps: float,
              takeoff_mps: float, default_radius_m: float, alt_radius_m: float) -> Guidance:
        """The reference to track at `now`; advances legs and records reached waypoints."""
        if self.store.version != self._version:  # a new upload, a clear or a new current item while flying
            if self.ready:
                self.start(p_enu, False, 0.0)
            else:
                self._finish()
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        if self.complete or not self._legs:
            return Guidance(self._ref.copy(), np.zeros(3), self._yaw)
        taking_off = self._leg == NO_LEG
        leg = None if taking_off else self._legs[self._leg]
        horiz = takeoff_mps if taking_off else (leg.speed_mps if math.isfinite(leg.speed_mps) else cruise_mps)
        v_ref = self._advance(dt, horiz, takeoff_mps if taking_off else climb_mps, descent_mps)
        err = np.asarray(p_enu, float) - self._goal
        radius = default_radius_m if leg is None or not (leg.radius_m > 0) else leg.radius_m
        if np.all(self._ref == self._goal) and math.hypot(err[0], err[1]) <= radius and abs(err[2]) <= alt_radius_m:
            if taking_off:
                self._select(self._next_leg)
            else:
                if self._arrived_at is None:
                    self._arrived_at = now
                    self.reached.append(leg.seq)
                if now - self._arrived_at >= leg.hold_s:
                    if self._leg + 1 < len(self._legs):
                        self._select(self._leg + 1)
                    else:
                        self._finish()
        return Guidance(self._ref.copy(), v_ref, self._yaw)

    def _advance(self, dt: float, horiz_mps: float, up_mps: float, down_mps: float) -> np.ndarray:
        self._ref, v = advance_reference(self._ref, self._goal, dt, horiz_mps, up_mps, down_mps)
        return v

    def _finish(self) -> None:
        self.complete = True
        self._goal = self._ref.copy()

    def status(self, in_mission_mode: bool) -> MissionStatus:
        """MISSION_CURRENT's fields now (PX4 `MavlinkMissionManager::send_mission_current`)."""
        total = len(self.store.items)
        if total == 0:
            return MissionStatus(seq=0, total=UINT16_MAX, state=M.MISSION_STATE_NO_MISSION, mode=0)
        if self.complete:
            state = M.MISSION_STATE_COMPLETE
        elif not self.started:
            state = M.MISSION_STATE_NOT_STARTED
        else:
            state = M.MISSION_STATE_ACTIVE if in_mission_mode else M.MISSION_STATE_PAUSED
        return MissionStatus(seq=self.store.current, total=total, state=state, mode=1 if in_mission_mode else 2)
