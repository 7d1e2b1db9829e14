"""PX4 wire conventions, in one home: dialect, custom modes, ids and ports, type masks.

Pure: no sockets. Sources: PX4 `px4_custom_mode.h`, `px4-rc.mavlink` (see docs/px4-mavlink.md).
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from pymavlink.dialects.v20 import common as mavlink2  # the MAVLink 2 dialect module itself: no mavutil

MAV_COMP_ID_AUTOPILOT1 = mavlink2.MAV_COMP_ID_AUTOPILOT1
MAV_COMP_ID_MISSIONPLANNER = mavlink2.MAV_COMP_ID_MISSIONPLANNER
GCS_SYSTEM_ID = 245  # what MAVSDK uses as a ground station; never 255 (QGC) for a vehicle

# q + thrust, body rates ignored: the combination PX4 supports for multicopter attitude offboard.
ATTITUDE_THRUST_TYPE_MASK = (
    mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
    | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
    | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
)
THRUST_BODY_SET = 32  # ATTITUDE_TARGET_TYPEMASK_THRUST_BODY_SET, absent from pymavlink's bundled common.xml

# PX4's AUTOPILOT_VERSION capabilities (Mavlink::send_autopilot_capabilities), less FLIGHT_TERMINATION: 58623.
PX4_CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE  # INT32 values travel as their 4 bytes in the float
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_FTP
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_RESERVED3  # formerly SET_ACTUATOR_TARGET, still set by PX4
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)


PX4_MAIN_MODE_AUTO = 4  # the main mode whose sub mode selects HOLD, LAND, ...
PX4_MAIN_MODE_POSCTL = 3  # its sub mode selects Position (0) or Orbit (1)
MESSAGE_INTERVAL_DISABLE_US = -1.0  # MAV_CMD_SET_MESSAGE_INTERVAL param2 that switches a stream off
ARM_FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that forces (PX4 Commander)
COMMAND_INT_ONLY_SENTINEL = 2**31 - 1  # COMMAND_LONG param5 = param6 = INT32_MAX: PX4 denies it


SIMULATED_PX4_VERSION = (1, 15, 0)  # the PX4 release whose behaviour Swarmlink's simulated vehicle follows
SIMULATED_BATTERY_CELLS, SIMULATED_CELL_MV = 4, 4050  # its battery: constant (no battery model)


def release_number(major: int, minor: int, patch: int) -> int:
    """A version as PX4 encodes it (AUTOPILOT_VERSION's versions, ULog's ver_sw_release): 0xAABBCCTT, TT = 255 for
    a release."""
    return (major << 24) | (minor << 16) | (patch << 8) | 255


class Px4Mode(Enum):
    """PX4 flight modes as (main_mode, sub_mode); custom_mode = main << 16 | sub << 24."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    ORBIT = (3, 1)  # POSCTL.ORBIT (DO_ORBIT)
    TAKEOFF = (4, 2)
    HOLD = (4, 3)  # AUTO.LOITER
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    ACRO = (5, 0)
    OFFBOARD = (6, 0)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @classmethod
    def from_custom_mode(cls, custom_mode: int) -> "Px4Mode | None":
        return cls.from_set_mode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

    @classmethod
    def from_set_mode(cls, main: int, sub: int) -> "Px4Mode | None":
        """DO_SET_MODE param2 / param3 -> mode (sub only matters for AUTO)."""
        for mode in cls:
            m_main, m_sub = mode.value
            if m_main == main and (m_sub == sub or main not in (PX4_MAIN_MODE_AUTO, PX4_MAIN_MODE_POSCTL)):
                return mode
        return None

    def set_mode_params(self, armed: bool) -> tuple[float, float, float]:
        """DO_SET_MODE param1..3: base mode (custom + armed flag), main mode, sub mode (as MAVSDK sends)."""
        main, sub = self.value
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return float(base), float(main), float(sub)


# PX4 SITL's port conventions (px4-rc.mavlink): instance i's onboard link listens on 14580 + i and
# sends to 14540 + i; its GCS link listens on 18570 + i and sends to QGroundControl on 14550.
PX4_ONBOARD_VEHICLE_BASE_PORT = 14580
PX4_ONBOARD_GCS_BASE_PORT = 14540
PX4_GCS_LINK_BASE_PORT = 18570
QGC_PORT = 14550


# The streams PX4 sends by default (`mavlink_main.cpp` `streams_mode_onboard[]` / `streams_mode_normal[]`,
# main 2025/26), in Hz, for the messages this project's vehicle implements; HEARTBEAT and MISSION_CURRENT are
# PX4's always-on 1 Hz. PX4's "unlimited" GPS_RAW_INT (every GPS update) is the simulated GPS's 10 Hz.
# The agent switches off every onboard stream it does not consume (gcs.agent.vehicle_client).
_M = mavlink2
ONBOARD_STREAM_RATES_HZ: dict[int, float] = {
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, _M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    _M.MAVLINK_MSG_ID_TIMESYNC: 10.0, _M.MAVLINK_MSG_ID_HIGHRES_IMU: 50.0, _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
    _M.MAVLINK_MSG_ID_ATTITUDE: 100.0, _M.MAVLINK_MSG_ID_ALTITUDE: 10.0, _M.MAVLINK_MSG_ID_ODOMETRY: 30.0,
    _M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0, _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
    _M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, _M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0, _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0,
    _M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0, _M.MAVLINK_MSG_ID_GPS_RAW_INT: 10.0, _M.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    _M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 10.0, _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 10.0,
    _M.MAVLINK_MSG_ID_RC_CHANNELS: 20.0, _M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0, _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 10.0,
    _M.MAVLINK_MSG_ID_SYS_STATUS: 5.0, _M.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0, _M.MAVLINK_MSG_ID_VFR_HUD: 10.0,
    _M.MAVLINK_MSG_ID_VIBRATION: 0.5,
}
NORMAL_STREAM_RATES_HZ: dict[int, float] = {  # no TIMESYNC, SYSTEM_TIME, HIGHRES_IMU or ODOMETRY on a GCS link
    _M.MAVLINK_MSG_ID_HEARTBEAT: 1.0, _M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    _M.MAVLINK_MSG_ID_ALTITUDE: 1.0, _M.MAVLINK_MSG_ID_ATTITUDE: 15.0, _M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
    _M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 2.0, _M.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5,
    _M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 0.5, _M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    _M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0, _M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 1.0,
    _M.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0, _M.MAVLINK_MSG_ID_HOME_POSITION: 0.5, _M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 1.0,
    _M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 1.0, _M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 1.5,
    _M.MAVLINK_MSG_ID_RC_CHANNELS: 5.0, _M.MAVLINK_MSG_ID_SCALED_PRESSURE: 1.0, _M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 1.0,
    _M.MAVLINK_MSG_ID_SYS_STATUS: 1.0, _M.MAVLINK_MSG_ID_VFR_HUD: 4.0, _M.MAVLINK_MSG_ID_VIBRATION: 0.1,
}


@dataclass(frozen=True)
class VehicleEndpoints:
    """One vehicle's MAVLink identity and ports (PX4 SITL onboard link convention)."""

    instance: int
    system_id: int
    component_id: int
    host: str
    vehicle_port: int  # the vehicle binds this (PX4: 14580 + i)
    gcs_port: int  # the vehicle sends here, where its controller listens (PX4: 14540 + i)


def vehicle_endpoints(system_id: int, instance: int, host: str, vehicle_base_port: int, gcs_base_port: int,
                      vehicle_port: int | None = None, gcs_port: int | None = None) -> VehicleEndpoints:
    """PX4 instance i (the agent's position in the list) -> ports base + i unless given (no cap at 10);
    the system id is the agent id."""
    return VehicleEndpoints(
        instance=instance,
        system_id=system_id,
        component_id=MAV_COMP_ID_AUTOPILOT1,
        host=host,
        vehicle_port=vehicle_base_port + instance if vehicle_port is None else vehicle_port,
        gcs_port=gcs_base_port + instance if gcs_port is None else gcs_port,
    )


MAX_VEHICLE_SYSTEM_ID = 254  # 255 is what QGroundControl uses
INSTANCE_PORT_STRIDE = 100  # swarm instance K moves every port of the swarm by K * 100 (`gcs up --instance K`)


def swarm_wire_problems(n_agents: int, vehicle_base_port: int, gcs_base_port: int) -> list[str]:
    """Why a swarm of n cannot be flown as MAVLink processes with these ports (empty if it can)."""
    problems = []
    if n_agents > MAX_VEHICLE_SYSTEM_ID:
        problems.append(f"{n_agents} agents: MAVLink system ids go up to {MAX_VEHICLE_SYSTEM_ID} (use gcs sim for larger swarms)")
    low, high = sorted((vehicle_base_port, gcs_base_port))
    if low + n_agents > high:
        problems.append(f"mavlink port ranges {low}..{low + n_agents - 1} and {high}.. overlap for {n_agents} agents")
    if high + n_agents - 1 > 65535:
        problems.append(f"mavlink ports {high}..{high + n_agents - 1} exceed 65535")
    return problems
