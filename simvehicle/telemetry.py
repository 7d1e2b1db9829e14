"""Telemetry: what the vehicle publishes (a snapshot in wire frames) and the encoders of its state streams
(the sensor, estimator and time streams are in `sensors`; the scheduler in `streams`). Sans-IO."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from gcs.mavlink.px4 import (PX4_CAPABILITIES, SIMULATED_BATTERY_CELLS, SIMULATED_CELL_MV, SIMULATED_PX4_VERSION,
                             VehicleEndpoints, mavlink2, release_number)
from gcs.runtime import os_release, source_revision

# SYS_STATUS sensor bits gyro|accel|mag|abs-pressure|GPS|PREARM_CHECK (§2.4): MAVSDK shows the vehicle healthy.
SENSOR_BITS = (
    mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink2.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink2.MAV_SYS_STATUS_SENSOR_GPS
    | mavlink2.MAV_SYS_STATUS_PREARM_CHECK
)
FLIGHT_SW_VERSION = SIMULATED_PX4_VERSION  # reported as PX4 v1.15.0, official
BATTERY_CELLS, BATTERY_CELL_MV = SIMULATED_BATTERY_CELLS, SIMULATED_CELL_MV

CAPABILITIES = PX4_CAPABILITIES  # what this vehicle advertises: PX4's set (geofence and rally points included)
UINT16_MAX = 0xFFFF


@dataclass(frozen=True)
class MissionStatus:
    """MISSION_CURRENT's fields (PX4 `MavlinkMissionManager::send_mission_current`)."""

    seq: int = 0
    total: int = UINT16_MAX  # UINT16_MAX: no mission
    state: int = mavlink2.MISSION_STATE_NO_MISSION
    mode: int = 0  # 1: in mission mode, 2: suspended


class Snapshot(Protocol):
    """One instant of the vehicle, already in wire frames (NED / FRD) and wire units (see `snapshot`)."""

    time_boot_ms: int
    time_usec: int  # since boot
    p_ned_m: np.ndarray  # relative to the spawn point (this vehicle's local origin)
    height_m: float  # above the spawn point (flat ground), i.e. ENU z - spawn z
    v_ned_mps: np.ndarray
    q_ned_frd: np.ndarray  # (w, x, y, z)
    euler_ned_rad: np.ndarray  # roll, pitch, yaw
    rates_frd_rad_s: np.ndarray
    target_q_ned_frd: np.ndarray
    target_thrust: float  # normalised 0..1
    target_type_mask: int
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    base_mode: int
    custom_mode: int
    system_status: int
    landed_state: int
    errors_comm: int
    load_permille: int
    time_unix_usec: int  # wall clock (UTC), for SYSTEM_TIME and GPS_RAW_INT
    target_p_ned_m: np.ndarray  # the autopilot's position target, NaN when it has none (offboard)
    target_v_ned_mps: np.ndarray
    target_euler_ned_rad: np.ndarray  # the attitude setpoint as roll, pitch, yaw
    specific_force_frd_mps2: np.ndarray  # what an IMU measures
    mission: MissionStatus
    drop_rate_comm: int  # c%: frames lost on the way in, from the senders' sequence numbers
    arming_time_utc_us: int  # 0 while disarmed
    takeoff_time_utc_us: int  # 0 until it takes off armed
    flight_number: int  # armings since boot


@dataclass(frozen=True)
class Identity:
    """What does not change while the process runs."""

    endpoints: VehicleEndpoints
    home_lat_deg: float
    home_lon_deg: float
    home_alt_m: float  # home = the spawn point (lat/lon deg, alt m AMSL), like PX4's boot position
    position_estimate: bool = True  # False (vehicle.position_estimate): as PX4 without GPS or vision


# Not sent without a position estimate (PX4's streams skip an invalid local / global position)
POSITION_STREAMS = frozenset({mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                              mavlink2.MAVLINK_MSG_ID_ODOMETRY})


Encoder = Callable[["mavlink2.MAVLink", Snapshot, Identity], "mavlink2.MAVLink_message"]


def heartbeat(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    return mav.heartbeat_encode(type=mavlink2.MAV_TYPE_QUADROTOR, autopilot=mavlink2.MAV_AUTOPILOT_PX4,
                                base_mode=s.base_mode, custom_mode=s.custom_mode, system_status=s.system_status,
                                mavlink_version=3)


def sys_status(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    return mav.sys_status_encode(
        onboard_control_sensors_present=SENSOR_BITS, onboard_control_sensors_enabled=SENSOR_BITS,
        onboard_control_sensors_health=SENSOR_BITS, load=s.load_permille,
        voltage_battery=BATTERY_CELLS * BATTERY_CELL_MV, current_battery=-1, battery_remaining=100,
        drop_rate_comm=s.drop_rate_comm, errors_comm=min(s.errors_comm, 0xFFFF), errors_count1=0, errors_count2=0,
        errors_count3=0, errors_count4=0)


def extended_sys_state(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    return mav.extended_sys_state_encode(vtol_state=mavlink2.MAV_VTOL_STATE_UNDEFINED, landed_state=s.landed_state)


def local_position_ned(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    p, v = s.p_ned_m, s.v_ned_mps
    return mav.local_position_ned_encode(time_boot_ms=s.time_boot_ms, x=p[0], y=p[1], z=p[2], vx=v[0], vy=v[1], vz=v[2])


def attitude_quaternion(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    q, w = s.q_ned_frd, s.rates_frd_rad_s
    return mav.attitude_quaternion_encode(time_boot_ms=s.time_boot_ms, q1=q[0], q2=q[1], q3=q[2], q4=q[3],
                                          rollspeed=w[0], pitchspeed=w[1], yawspeed=w[2], repr_offset_q=(1, 0, 0, 0))


def attitude(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    e, w = s.euler_ned_rad, s.rates_frd_rad_s
    return mav.attitude_encode(time_boot_ms=s.time_boot_ms, roll=e[0], pitch=e[1], yaw=e[2],
                               rollspeed=w[0], pitchspeed=w[1], yawspeed=w[2])


def attitude_target(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    # Unlike PX4 (issue #16465) the thrust field carries the normalised collective actually tracked.
    return mav.attitude_target_encode(time_boot_ms=s.time_boot_ms, type_mask=s.target_type_mask,
                                      q=[float(c) for c in s.target_q_ned_frd], body_roll_rate=0.0,
                                      body_pitch_rate=0.0, body_yaw_rate=0.0, thrust=s.target_thrust)


def global_position_int(mav: "mavlink2.MAVLink", s: Snapshot, ident: Identity) -> "mavlink2.MAVLink_message":
    v = s.v_ned_mps
    hdg = math.degrees(float(s.euler_ned_rad[2])) % 360.0
    return mav.global_position_int_encode(
        time_boot_ms=s.time_boot_ms, lat=round(s.lat_deg * 1e7), lon=round(s.lon_deg * 1e7),
        alt=round(s.alt_amsl_m * 1e3), relative_alt=round(s.height_m * 1e3),
        vx=_clip_i16(v[0] * 100), vy=_clip_i16(v[1] * 100), vz=_clip_i16(v[2] * 100), hdg=round(hdg * 100) % 36000)


def altitude(mav: "mavlink2.MAVLink", s: Snapshot, ident: Identity) -> "mavlink2.MAVLink_message":
    up = s.height_m  # flat ground at the spawn height
    return mav.altitude_encode(time_usec=s.time_usec, altitude_monotonic=s.alt_amsl_m, altitude_amsl=s.alt_amsl_m,
                               altitude_local=up, altitude_relative=up, altitude_terrain=up, bottom_clearance=up)


def battery_status(mav: "mavlink2.MAVLink", s: Snapshot, _: Identity) -> "mavlink2.MAVLink_message":
    cells = [BATTERY_CELL_MV] * BATTERY_CELLS + [0xFFFF] * (10 - BATTERY_CELLS)
    return mav.battery_status_encode(id=0, battery_function=mavlink2.MAV_BATTERY_FUNCTION_ALL,
                                     type=mavlink2.MAV_BATTERY_TYPE_LIPO, temperature=0x7FFF, voltages=cells,
                                     current_battery=-1, current_consumed=-1, energy_consumed=-1,
                                     battery_remaining=100)


def home_position(mav: "mavlink2.MAVLink", s: Snapshot, ident: Identity) -> "mavlink2.MAVLink_message":
    return mav.home_position_encode(latitude=round(ident.home_lat_deg * 1e7), longitude=round(ident.home_lon_deg * 1e7),
                                    altitude=round(ident.home_alt_m * 1e3), x=0.0, y=0.0, z=0.0, q=[1.0, 0.0, 0.0, 0.0],
                                    approach_x=0.0, approach_y=0.0, approach_z=0.0, time_usec=s.time_usec)


def autopilot_version(mav: "mavlink2.MAVLink", s: Snapshot, ident: Identity) -> "mavlink2.MAVLink_message":
    """As PX4 fills it: the flight software's version and the first 8 bytes of its git hash (here Swarmlink's,
    where it runs from a checkout), the OS's version (the kernel's release)."""
    rev = source_revision()
    return mav.autopilot_version_encode(
        capabilities=CAPABILITIES, flight_sw_version=release_number(*FLIGHT_SW_VERSION),
        middleware_sw_version=0, os_sw_version=release_number(*os_release()), board_version=0,
        flight_custom_version=list(bytes.fromhex(rev[:16])) if rev else [0] * 8, middleware_custom_version=[0] * 8,
        os_custom_version=[0] * 8, vendor_id=0, product_id=0, uid=ident.endpoints.system_id)


CORE_ENCODERS: dict[int, Encoder] = {
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mavlink2.MAVLINK_MSG_ID_ALTITUDE: altitude,
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mavlink2.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
}


def _clip_i16(x: float) -> int:
    return int(max(-32768, min(32767, round(x))))
