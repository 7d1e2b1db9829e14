"""The commands that change how the vehicle flies, as PX4's Commander and navigator answer them (arm, modes,
takeoff, land, mission start, Return, Go to, Orbit, change speed): COMMAND_LONG / COMMAND_INT parameters in,
a MAV_RESULT and the messages to send at once out. Pure but for the vehicle state it is handed.

Parameters arrive as PX4's `vehicle_command` holds them: from COMMAND_INT, param5/6 = x/y * 1e-7 (degrees; both
INT32_MAX -> NaN) and param7 = z as sent, whatever the frame says (PX4's `handle_message_command_int`; MAVSDK sends
AMSL altitudes in the default frame), see `command_int_params`.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

from gcs.control.frames import wrap_angle
from gcs.mavlink.px4 import ARM_FORCE_MAGIC, Px4Mode, mavlink2

from .mission import MissionStore
from .mission_flight import Geo
from .navigator import ORBIT_DEFAULT_SPEED_MPS, ORBIT_RADIUS_MAX_M, ORBIT_RADIUS_MIN_M, GoTo, Orbit, OrbitYaw
from .state import FlightState

M = mavlink2
Result = tuple[int, list[int]]
INT32_MAX = 2**31 - 1
NAN_AS_INT = 0x7FF80000  # a float NaN's high word sent as an int: PX4 denies a COMMAND_INT whose x and y are it
SPEED_DEFAULT = -2.0  # DO_CHANGE_SPEED param2: back to the default (MPC_XY_CRUISE); -1: unchanged
CHANGE_SPEED_GROUND_TYPES = (0, 1)  # airspeed, ground speed: the same for a multicopter


def finite_int(x: float, default: int = -1) -> int:
    return int(round(x)) if math.isfinite(x) else default


def command_int_params(msg: "M.MAVLink_message") -> tuple[float, ...] | None:
    """COMMAND_INT's fields as PX4's `vehicle_command` holds them (x, y in degrees, z as sent); None for what PX4
    denies (x and y a NaN's bit pattern)."""
    if msg.x == NAN_AS_INT and msg.y == NAN_AS_INT:
        return None
    if msg.x == INT32_MAX and msg.y == INT32_MAX:
        x = y = math.nan
    else:
        x, y = msg.x / 1e7, msg.y / 1e7
    return (msg.param1, msg.param2, msg.param3, msg.param4, x, y, msg.z)


class Commander:
    """The flight commands of one vehicle; `table` maps MAV_CMD -> handler(now, params) -> (MAV_RESULT, ids)."""

    def __init__(self, fsm: FlightState, missions: MissionStore, geo: Geo) -> None:
        self.fsm, self.missions, self.geo = fsm, missions, geo
        self.table: dict[int, Callable[[float, tuple[float, ...]], Result]] = {
            M.MAV_CMD_COMPONENT_ARM_DISARM: self.arm,
            M.MAV_CMD_DO_SET_MODE: self.set_mode,
            M.MAV_CMD_NAV_LAND: lambda now, _p: (fsm.request_mode(now, Px4Mode.LAND), []),
            M.MAV_CMD_NAV_TAKEOFF: lambda now, _p: (fsm.request_mode(now, Px4Mode.TAKEOFF), []),
            M.MAV_CMD_NAV_RETURN_TO_LAUNCH: lambda now, _p: (fsm.request_mode(now, Px4Mode.RTL), []),
            M.MAV_CMD_MISSION_START: self.mission_start,
            M.MAV_CMD_DO_REPOSITION: self.reposition,
            M.MAV_CMD_DO_ORBIT: self.orbit,
            M.MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self.reboot,
        }

    def arm(self, now: float, p: tuple[float, ...]) -> Result:
        arm = finite_int(p[0])
        if arm not in (0, 1):
            return M.MAV_RESULT_DENIED, []
        return self.fsm.request_arm(now, bool(arm), force=finite_int(p[1]) == ARM_FORCE_MAGIC), []

    def set_mode(self, now: float, p: tuple[float, ...]) -> Result:
        if not finite_int(p[0], 0) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return M.MAV_RESULT_DENIED, []  # only PX4 custom modes (param2 main, param3 sub)
        return self.fsm.request_mode(now, Px4Mode.from_set_mode(finite_int(p[1]), finite_int(p[2], 0))), []

    def mission_start(self, now: float, p: tuple[float, ...]) -> Result:
        """MAV_CMD_MISSION_START: from item param1 (if valid), arm if needed, then MISSION (PX4 Commander)."""
        if not self.missions.items:
            return M.MAV_RESULT_DENIED, []
        first = p[0]
        if math.isfinite(first) and first >= 0:
            if not self.missions.set_current(int(first)):
                return M.MAV_RESULT_DENIED, []
        if self.fsm.request_mode(now, Px4Mode.MISSION) != M.MAV_RESULT_ACCEPTED:
            return M.MAV_RESULT_TEMPORARILY_REJECTED, []
        if self.fsm.request_arm(now, True) != M.MAV_RESULT_ACCEPTED:
            return M.MAV_RESULT_TEMPORARILY_REJECTED, []
        return M.MAV_RESULT_ACCEPTED, [M.MAVLINK_MSG_ID_MISSION_CURRENT]

    def _point(self, lat: float, lon: float, alt: float) -> np.ndarray:
        """A command's position in world ENU; NaN latitude/longitude or altitude: where the vehicle is."""
        here = self.fsm.position
        g = self.geo
        p = g.to_enu(lat, lon, g.alt0_m) if math.isfinite(lat) and math.isfinite(lon) else here.copy()
        p[2] = g.up(alt) if math.isfinite(alt) else here[2]
        return p

    def reposition(self, now: float, p: tuple[float, ...]) -> Result:
        """DO_REPOSITION (QGroundControl's Go to, MAVSDK goto_location): param1 ground speed (< 0: cruise), param2
        bit 0 switch to HOLD, param4 yaw (rad, NED heading; NaN: keep), param5-7 the point."""
        if not all(math.isfinite(v) or math.isnan(v) for v in p):
            return M.MAV_RESULT_DENIED, []
        goal = self._point(p[4], p[5], p[6])
        if not np.isfinite(goal).all():
            return M.MAV_RESULT_DENIED, []
        yaw = float(wrap_angle(math.pi / 2 - p[3])) if math.isfinite(p[3]) else None
        speed = p[0] if math.isfinite(p[0]) else -1.0
        flags = finite_int(p[1], 0)
        if flags != M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:  # PX4's Commander: the mode-change bit alone
            return M.MAV_RESULT_UNSUPPORTED, []
        return self.fsm.request_goto(now, GoTo(goal=goal, speed_mps=speed, yaw_rad=yaw), True), []

    def orbit(self, now: float, p: tuple[float, ...]) -> Result:
        """DO_ORBIT: param1 radius (m, > 0 clockwise), param2 tangential speed (NaN: 1 m/s), param3 yaw
        behaviour, param5-7 the centre (NaN: here)."""
        radius = p[0]
        if not (math.isfinite(radius) and ORBIT_RADIUS_MIN_M <= abs(radius) <= ORBIT_RADIUS_MAX_M):
            return M.MAV_RESULT_DENIED, []
        speed = abs(p[1]) if math.isfinite(p[1]) else ORBIT_DEFAULT_SPEED_MPS
        b = self.fsm.behaviour  # FlightTaskOrbit: no faster than the centripetal acceleration allows
        speed = min(speed, b.cascade_limits.xy_vel_max_mps, math.sqrt(b.brake_mps2 * abs(radius)))
        try:
            yaw = OrbitYaw(finite_int(p[2], 0))
        except ValueError:
            yaw = OrbitYaw.FRONT_TO_CENTER
        center = self._point(p[4], p[5], p[6])
        return self.fsm.request_orbit(now, Orbit(center=center, radius_m=radius, speed_mps=speed, yaw=yaw)), []

    def reboot(self, now: float, p: tuple[float, ...]) -> Result:
        """PREFLIGHT_REBOOT_SHUTDOWN: denied while armed, as PX4 denies it; disarmed, this vehicle cannot reboot
        (restart its process instead): UNSUPPORTED."""
        if self.fsm.armed:
            self.fsm.outbox.append((M.MAV_SEVERITY_CRITICAL, "Reboot denied: disarm first"))
            return M.MAV_RESULT_DENIED, []
        return M.MAV_RESULT_UNSUPPORTED, []

    def change_speed(self, now: float, p: tuple[float, ...]) -> Result:
        """DO_CHANGE_SPEED: param1 speed type (airspeed or ground speed), param2 speed (-1 unchanged, -2 default):
        the cruise speed of Go to, Return and the mission from now on (PX4's navigator `set_cruising_speed`)."""
        kind, speed = finite_int(p[0]), p[1]
        if kind not in CHANGE_SPEED_GROUND_TYPES or not math.isfinite(speed):
            return M.MAV_RESULT_DENIED, []
        if speed == SPEED_DEFAULT:
            self.fsm.speed_override_mps = None
        elif speed > 0:
            self.fsm.speed_override_mps = min(speed, self.fsm.behaviour.cascade_limits.xy_vel_max_mps)
        elif speed != -1.0:
            return M.MAV_RESULT_DENIED, []
        return M.MAV_RESULT_ACCEPTED, []
