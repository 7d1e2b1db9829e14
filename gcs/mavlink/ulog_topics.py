"""The PX4 topics a flight log carries, with PX4's uORB names and field names (`msg/*.msg`) so that PX4's tools
(pyulog, Flight Review, PlotJuggler) and a user's scripts read a Swarmlink log as they read a PX4 one; each
topic's default logging interval is PX4's (`src/modules/logger/logged_topics.cpp`). Values are in PX4's
frames and units: local NED about the origin, FRD body, SI, microseconds. Only the fields the simulated vehicle
has are carried (a reader finds fields by name, not by position)."""
from __future__ import annotations

from dataclasses import dataclass

from .px4 import Px4Mode
from .ulog import Topic


@dataclass(frozen=True)
class LoggedTopic:
    topic: Topic
    interval_s: float  # PX4's default logging interval; 0: every update


def _topic(name: str, *fields: str) -> Topic:
    return Topic(name, (("uint64_t", "timestamp"),) + tuple(tuple(f.split(" ")) for f in fields))  # type: ignore[misc]


VEHICLE_LOCAL_POSITION = LoggedTopic(_topic(
    "vehicle_local_position", "uint64_t timestamp_sample", "uint64_t ref_timestamp", "double ref_lat",
    "double ref_lon", "float x", "float y", "float z", "float vx", "float vy", "float vz", "float z_deriv",
    "float ax", "float ay", "float az", "float heading", "float ref_alt", "float dist_bottom", "float eph",
    "float epv", "float evh", "float evv", "bool xy_valid", "bool z_valid", "bool v_xy_valid", "bool v_z_valid",
    "bool xy_global", "bool z_global", "bool dist_bottom_valid"), 0.1)
VEHICLE_ATTITUDE = LoggedTopic(_topic(
    "vehicle_attitude", "uint64_t timestamp_sample", "float[4] q", "float[4] delta_q_reset",
    "uint8_t quat_reset_counter"), 0.05)
VEHICLE_ANGULAR_VELOCITY = LoggedTopic(_topic(
    "vehicle_angular_velocity", "uint64_t timestamp_sample", "float[3] xyz", "float[3] xyz_derivative"), 0.02)
VEHICLE_ATTITUDE_SETPOINT = LoggedTopic(_topic(
    "vehicle_attitude_setpoint", "float yaw_sp_move_rate", "float[4] q_d", "float[3] thrust_body"), 0.05)
VEHICLE_STATUS = LoggedTopic(_topic(
    "vehicle_status", "uint64_t armed_time", "uint64_t takeoff_time", "uint64_t nav_state_timestamp",
    "uint8_t arming_state", "uint8_t nav_state", "uint8_t vehicle_type", "uint8_t system_type",
    "uint8_t system_id", "uint8_t component_id", "bool failsafe", "bool gcs_connection_lost"), 0.0)
BATTERY_STATUS = LoggedTopic(_topic(
    "battery_status", "float voltage_v", "float current_a", "float discharged_mah", "float remaining",
    "uint8_t cell_count", "uint8_t id", "bool connected"), 0.2)
VEHICLE_COMMAND = LoggedTopic(_topic(
    "vehicle_command", "double param5", "double param6", "float param1", "float param2", "float param3",
    "float param4", "float param7", "uint32_t command", "uint8_t target_system", "uint8_t target_component",
    "uint8_t source_system", "uint16_t source_component", "uint8_t confirmation", "bool from_external"), 0.0)
VEHICLE_COMMAND_ACK = LoggedTopic(_topic(
    "vehicle_command_ack", "int32_t result_param2", "uint32_t command", "uint8_t result", "uint8_t result_param1",
    "uint8_t target_system", "uint16_t target_component", "bool from_external"), 0.0)

FLIGHT_LOG_TOPICS = (VEHICLE_LOCAL_POSITION, VEHICLE_ATTITUDE, VEHICLE_ANGULAR_VELOCITY, VEHICLE_ATTITUDE_SETPOINT,
                     VEHICLE_STATUS, BATTERY_STATUS, VEHICLE_COMMAND, VEHICLE_COMMAND_ACK)

# vehicle_status
ARMING_STATE_DISARMED = 1
ARMING_STATE_ARMED = 2
VEHICLE_TYPE_ROTARY_WING = 1
NAV_STATE = {  # NAVIGATION_STATE_* of each PX4 mode
    Px4Mode.MANUAL: 0, Px4Mode.ALTCTL: 1, Px4Mode.POSCTL: 2, Px4Mode.MISSION: 3, Px4Mode.HOLD: 4, Px4Mode.RTL: 5,
    Px4Mode.ACRO: 10, Px4Mode.OFFBOARD: 14, Px4Mode.STABILIZED: 15, Px4Mode.TAKEOFF: 17, Px4Mode.LAND: 18,
    Px4Mode.ORBIT: 21,
}
