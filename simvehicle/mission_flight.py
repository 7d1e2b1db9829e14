"""Flying the stored mission in MISSION mode, as PX4's navigator flies a multicopter mission: item by item from
the current one. NAV_TAKEOFF climbs to its altitude at MPC_TKO_SPEED (started on the ground with a waypoint
first, the vehicle takes off to MIS_TAKEOFF_ALT first); NAV_WAYPOINT and NAV_LOITER_TIME (NAV_LOITER_UNLIM: for ever) are reached inside
their acceptance radius (param2, else NAV_ACC_RAD) and NAV_MC_ALT_RAD, then held for their time (param1);
NAV_DELAY waits where it is; NAV_LAND flies over its point, then lands (the vehicle disarms and the mission is
complete); NAV_RETURN_TO_LAUNCH hands over to Return. DO_CHANGE_SPEED sets the speed of the items after it,
DO_JUMP repeats a stretch (param2 times, -1 for ever), payload items are stepped over. MISSION_ITEM_REACHED for
each position item reached; after the last item the vehicle holds there (mission complete). Pure.

The guidance is a reference point moving toward the goal at the allowed speed; the vehicle's own position
controller (`autopilot.position_command`, the one HOLD uses) tracks it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.control.frames import geodetic_to_enu_offset
from gcs.mavlink.px4 import mavlink2

from .guidance import Guidance, Speeds, advance_reference
from .mission import POSITION_COMMANDS, RELATIVE_FRAMES, SPEED_UNCHANGED, MissionItem, MissionStore
from .telemetry import UINT16_MAX, MissionStatus

M = mavlink2
IMPLICIT_TAKEOFF = -1
MAX_SPEED_MPS = 20.0  # a mission's DO_CHANGE_SPEED is capped here (MPC_XY_VEL_MAX's largest value)  # the item index of the takeoff a mission started on the ground begins with
NAV_COMMANDS = (*POSITION_COMMANDS, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY)


@dataclass(frozen=True, kw_only=True)
class Geo:
    """The world ENU origin (the scenario's home) and the vehicle's home altitude (relative frames)."""

    lat0_deg: float
    lon0_deg: float
    alt0_m: float
    home_alt_m: float

    def to_enu(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> np.ndarray:
        """A geodetic point in world ENU (about the scenario's home)."""
        return np.asarray(geodetic_to_enu_offset(lat_deg, lon_deg, alt_amsl_m, self.lat0_deg, self.lon0_deg,
                                                 self.alt0_m), dtype=float)

    def up(self, alt_amsl_m: float) -> float:
        """An altitude AMSL as world ENU z."""
        return alt_amsl_m - self.alt0_m

    def point(self, item: MissionItem, here: np.ndarray) -> np.ndarray:
        """An item's position in world ENU; latitude and longitude 0 (PX4: not given) keep `here`'s x, y."""
        alt = self.home_alt_m + item.z if item.frame in RELATIVE_FRAMES else item.z
        if item.x == 0 and item.y == 0:
            return np.array([here[0], here[1], self.up(alt)])
        return self.to_enu(item.x / 1e7, item.y / 1e7, alt)


@dataclass
class MissionRunner:
    """Progress through the mission; `reached` collects the MISSION_ITEM_REACHED sequence numbers to send.
    `landing` while a NAV_LAND descends, `wants_return` once a NAV_RETURN_TO_LAUNCH is reached (the state machine
    acts on both)."""

    store: MissionStore
    geo: Geo
    reached: list[int] = field(default_factory=list)
    started: bool = False
    complete: bool = False
    landing: bool = False
    wants_return: bool = False
    _index: int = 0  # the item flown (index into store.items), IMPLICIT_TAKEOFF while taking off first
    _resume: int = 0  # the item after the implicit takeoff
    _kind: int = M.MAV_CMD_NAV_WAYPOINT
    _version: int = -1
    _speed: float = math.nan  # the last DO_CHANGE_SPEED's, NaN: the cruise speed
    _jumps: dict[int, int] = field(default_factory=dict)  # DO_JUMP seq -> repeats left
    _ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _goal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _hold_s: float = 0.0
    _radius_m: float = math.nan
    _t: float | None = None
    _arrived_at: float | None = None
    _yaw: float | None = None

    @property
    def ready(self) -> bool:
        return any(it.command in NAV_COMMANDS for it in self.store.items)

    def start(self, p_enu: np.ndarray, on_ground: bool, takeoff_alt_m: float) -> None:
        """Enter MISSION at p_enu: from the store's current item, taking off first if on the ground."""
        self._version, self._speed, self._jumps, self._yaw = self.store.version, math.nan, {}, None
        self._ref, self._t, self.started = np.array(p_enu, float), None, True
        self.complete = self.landing = self.wants_return = False
        first = self.store.current
        if on_ground and self._next_nav(first) != M.MAV_CMD_NAV_TAKEOFF:
            self._index, self._resume, self._kind, self._arrived_at = IMPLICIT_TAKEOFF, first, M.MAV_CMD_NAV_TAKEOFF, None
            self._goal, self._hold_s, self._radius_m = self._ref + np.array([0.0, 0.0, max(takeoff_alt_m, 0.0)]), 0.0, math.nan
        else:
            self._select(first)

    def _next_nav(self, k: int) -> int | None:
        items = self.store.items
        while 0 <= k < len(items) and items[k].command not in NAV_COMMANDS:
            k += 1
        return items[k].command if 0 <= k < len(items) else None

    def _select(self, k: int) -> None:
        """Fly item k: the DO items on the way are done at once (speed, jumps, payload)."""
        items = self.store.items
        for _ in range(4 * len(items) + 4):  # a jump loop without any position item ends the mission
            if not 0 <= k < len(items):
                self._finish()
                return
            it = items[k]
            p1, p2, _p3, p4 = it.params
            if it.command == M.MAV_CMD_DO_CHANGE_SPEED:
                self._speed = self._speed if p2 == SPEED_UNCHANGED else min(p2, MAX_SPEED_MPS)
            elif it.command == M.MAV_CMD_DO_JUMP:
                left = self._jumps.setdefault(it.seq, int(p2))
                if left != 0:
                    self._jumps[it.seq] = left - 1 if left > 0 else left
                    k = int(p1)
                    continue
            elif it.command in NAV_COMMANDS:
                self._fly(k, it)
                return
            k += 1
        self._finish()

    def _fly(self, k: int, it: MissionItem) -> None:
        p1, p2, _p3, p4 = it.params
        self._index, self._kind, self._arrived_at, self.store.current = k, it.command, None, it.seq
        self._hold_s, self._radius_m = 0.0, math.nan
        if it.command in (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, M.MAV_CMD_NAV_DELAY):
            self._goal = self._ref.copy()
            self._hold_s = p1 if it.command == M.MAV_CMD_NAV_DELAY else 0.0
            return
        goal = self.geo.point(it, self._ref)
        if it.command == M.MAV_CMD_NAV_LAND:
            goal[2] = self._ref[2]  # over the point first, then down
        self._goal = goal
        if it.command in (M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME):
            self._hold_s = p1
        elif it.command == M.MAV_CMD_NAV_LOITER_UNLIM:
            self._hold_s = math.inf  # until the ground station moves the mission on
        if it.command == M.MAV_CMD_NAV_WAYPOINT:
            self._radius_m = p2
        if it.command == M.MAV_CMD_NAV_WAYPOINT and math.isfinite(p4):
            self._yaw = math.pi / 2 - math.radians(p4)  # NED heading -> ENU yaw

    def guide(self, now: float, p_enu: np.ndarray, speeds: Speeds, *, takeoff_mps: float, default_radius_m: float,
              alt_radius_m: float) -> Guidance:
        """The reference to track at `now`; advances items and records reached ones."""
        cruise_mps, climb_mps, descent_mps = speeds.cruise_mps, speeds.climb_mps, speeds.descent_mps
        if self.store.version != self._version:  # a new upload, a clear or a new current item while flying
            if self.ready:
                self.start(p_enu, False, 0.0)
            else:
                self._version = self.store.version
                self._finish()
        dt = 0.0 if self._t is None else max(0.0, now - self._t)
        self._t = now
        if self.complete or self.landing or self.wants_return:
            return Guidance(self._ref.copy(), np.zeros(3), self._yaw)
        taking_off = self._kind == M.MAV_CMD_NAV_TAKEOFF
        horiz = takeoff_mps if taking_off else (self._speed if math.isfinite(self._speed) else cruise_mps)
        self._ref, v_ref = advance_reference(self._ref, self._goal, dt, horiz, takeoff_mps if taking_off else climb_mps,
                                             descent_mps)
        err = np.asarray(p_enu, float) - self._goal
        radius = self._radius_m if self._radius_m > 0 else default_radius_m
        inside = math.hypot(err[0], err[1]) <= radius or self._kind == M.MAV_CMD_NAV_DELAY
        if np.all(self._ref == self._goal) and inside and (abs(err[2]) <= alt_radius_m or self._kind == M.MAV_CMD_NAV_DELAY):
            self._arrived(now)
        return Guidance(self._ref.copy(), v_ref, self._yaw)

    def _arrived(self, now: float) -> None:
        if self._index == IMPLICIT_TAKEOFF:
            self._select(self._resume)
            return
        if self._arrived_at is None:
            self._arrived_at = now
            if self._kind in POSITION_COMMANDS:
                self.reached.append(self.store.items[self._index].seq)
        if self._kind == M.MAV_CMD_NAV_LAND:
            self.landing = True
        elif self._kind == M.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.wants_return = True
            self.complete = True
        elif now - self._arrived_at >= self._hold_s:
            self._select(self._index + 1)

    def touched_down(self) -> None:
        """The NAV_LAND landed (the vehicle disarms): the mission is complete, and starts from its first item
        when flown again (PX4's mission reset after landing)."""
        self.landing, self.complete = False, True
        self.store.current = 0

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
