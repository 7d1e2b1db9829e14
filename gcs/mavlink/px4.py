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

# PX4's AUTOPILOT_VERSION capabilities (Mavlink::send_autopilot_capabilities): 58607.
PX4_CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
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
MESSAGE_INTERVAL_DISABLE_US = -1.0  # MAV_CMD_SET_MESSAGE_INTERVAL param2 that switches a stream off
ARM_FORCE_MAGIC = 21196  # COMPONENT_ARM_DISARM param2 that forces (PX4 Commander)
COMMAND_INT_ONLY_SENTINEL = 2**31 - 1  # COMMAND_LONG param5 = param6 = INT32_MAX: PX4 denies it


class Px4Mode(Enum):
    """PX4 flight modes as (main_mode, sub_mode); custom_mode = main << 16 | sub << 24."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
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
            if m_main == main and (m_sub == sub or main != PX4_MAIN_MODE_AUTO):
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


@dataclass(frozen=True)
class VehicleEndpoints:
    """One vehicle's MAVLink identity and ports (PX4 SITL onboard link convention)."""

    instance: int
    system_id: int
    component_id: int
    host: str
    vehicle_port: int  # the vehicle binds this (PX4: 14580 + i)
    gcs_port: int  # the vehicle sends here, where its controller listens (PX4: 14540 + i)


def vehicle_endpoints(agent_id: int, host: str, vehicle_base_port: int, gcs_base_port: int) -> VehicleEndpoints:
    """Agent id (1-based) -> PX4 instance i = id - 1, sysid i + 1, ports base + i (no cap at 10)."""
    instance = agent_id - 1
    return VehicleEndpoints(
        instance=instance,
        system_id=agent_id,
        component_id=MAV_COMP_ID_AUTOPILOT1,
        host=host,
        vehicle_port=vehicle_base_port + instance,
        gcs_port=gcs_base_port + instance,
    )


MAX_VEHICLE_SYSTEM_ID = 254  # 255 is what QGroundControl uses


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
