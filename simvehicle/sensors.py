"""Encoders of the PX4 streams that describe sensors, estimator, setpoints, outputs and time, filled from the
vehicle's snapshot as PX4's stream classes fill them (`src/modules/mavlink/streams/*.hpp`; field notes in
docs px4-streams). The simulated sensors are ideal apart from the scenario's noise. Sans-IO.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.control.frames import rotation_matrix
from gcs.mavlink.px4 import mavlink2

from .telemetry import Encoder, Identity, Snapshot

M = mavlink2
GPS_SATELLITES = 12  # a good SITL fix: 3D, 10-16 satellites, HDOP 0.7
GPS_HDOP, GPS_VDOP = 0.7, 1.0
GPS_H_ACC_M, GPS_V_ACC_M, GPS_VEL_ACC_MPS = 0.5, 0.8, 0.2
MAG_NED_GAUSS = np.array([0.21, 0.015, 0.43])  # the earth field near PX4's default home (Zurich)
SEA_LEVEL_HPA, ISA_LAPSE_K_PER_M, ISA_T0_K = 1013.25, 0.0065, 288.15
ESTIMATOR_FLAGS = (M.ESTIMATOR_ATTITUDE | M.ESTIMATOR_VELOCITY_HORIZ | M.ESTIMATOR_VELOCITY_VERT
                   | M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_POS_VERT_ABS
                   | M.ESTIMATOR_PRED_POS_HORIZ_REL | M.ESTIMATOR_PRED_POS_HORIZ_ABS)  # a healthy GPS flight
POSITION_FLAGS = (M.ESTIMATOR_POS_HORIZ_REL | M.ESTIMATOR_POS_HORIZ_ABS | M.ESTIMATOR_POS_VERT_ABS
                  | M.ESTIMATOR_PRED_POS_HORIZ_REL | M.ESTIMATOR_PRED_POS_HORIZ_ABS)
HIGHRES_FIELDS_ALL = 0x1FFF  # acc, gyro, mag, abs/diff pressure, pressure altitude, temperature
PWM_MIN_US, PWM_MAX_US, PWM_DISARMED_US = 1000, 2000, 900
MOTORS = 4
UINT16_UNUSED = 0xFFFF
RSSI_UNKNOWN = 255
TEMPERATURE_C = 25.0
# POSITION_TARGET_LOCAL_NED: position and velocity used; acceleration, yaw rate ignored
_POS_VEL_MASK = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE | M.POSITION_TARGET_TYPEMASK_AY_IGNORE
                 | M.POSITION_TARGET_TYPEMASK_AZ_IGNORE | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE)
_NOTHING_MASK = 0xFFFF & ~M.POSITION_TARGET_TYPEMASK_FORCE_SET  # every field ignored (attitude offboard)


def _armed(s: Snapshot) -> bool:
    return bool(s.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def _pressure_hpa(alt_amsl_m: float) -> float:
    return SEA_LEVEL_HPA * (1.0 - ISA_LAPSE_K_PER_M * alt_amsl_m / ISA_T0_K) ** 5.2559


def _cdeg(rad: float) -> int:
    return round(math.degrees(rad) % 360.0 * 100) % 36000


def gps_raw_int(mav: "M.MAVLink", s: Snapshot, ident: Identity) -> "M.MAVLink_message":
    """A 3D fix at the (noisy) position; time_usec is UTC, as PX4 sends it once GPS time is valid."""
    vn, ve, _vd = (float(x) for x in s.v_ned_mps)
    ground = math.hypot(vn, ve)
    return mav.gps_raw_int_encode(
        time_usec=s.time_unix_usec, fix_type=M.GPS_FIX_TYPE_3D_FIX if ident.position_estimate else M.GPS_FIX_TYPE_NO_FIX, lat=round(s.lat_deg * 1e7),
        lon=round(s.lon_deg * 1e7), alt=round(s.alt_amsl_m * 1e3), eph=round(GPS_HDOP * 100),
        epv=round(GPS_VDOP * 100), vel=min(round(ground * 100), UINT16_UNUSED - 1),
        cog=_cdeg(math.atan2(ve, vn)) if ground > 0.1 else 0, satellites_visible=GPS_SATELLITES,
        alt_ellipsoid=round(s.alt_amsl_m * 1e3), h_acc=round(GPS_H_ACC_M * 1e3), v_acc=round(GPS_V_ACC_M * 1e3),
        vel_acc=round(GPS_VEL_ACC_MPS * 1e3), hdg_acc=0, yaw=0)


def gps_global_origin(mav: "M.MAVLink", s: Snapshot, ident: Identity) -> "M.MAVLink_message":
    return mav.gps_global_origin_encode(latitude=round(ident.home_lat_deg * 1e7), longitude=round(ident.home_lon_deg * 1e7),
                                        altitude=round(ident.home_alt_m * 1e3), time_usec=s.time_usec)


def vfr_hud(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """airspeed NaN: a multicopter without an airspeed sensor, as PX4 sends it."""
    vn, ve, vd = (float(x) for x in s.v_ned_mps)
    return mav.vfr_hud_encode(airspeed=math.nan, groundspeed=math.hypot(vn, ve),
                              heading=round(math.degrees(float(s.euler_ned_rad[2])) % 360.0) % 360,
                              throttle=round(100 * s.target_thrust) if _armed(s) else 0, alt=s.alt_amsl_m, climb=-vd)


def position_target_local_ned(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """The autopilot's position target (HOLD, LAND, TAKEOFF, MISSION); all fields ignored in attitude offboard."""
    p, v = s.target_p_ned_m, s.target_v_ned_mps
    known = bool(np.all(np.isfinite(p)))
    return mav.position_target_local_ned_encode(
        time_boot_ms=s.time_boot_ms, coordinate_frame=M.MAV_FRAME_LOCAL_NED,
        type_mask=_POS_VEL_MASK if known else _NOTHING_MASK, x=float(p[0]), y=float(p[1]), z=float(p[2]),
        vx=float(v[0]), vy=float(v[1]), vz=float(v[2]), afx=math.nan, afy=math.nan, afz=math.nan,
        yaw=float(s.euler_ned_rad[2]) if known else math.nan, yaw_rate=math.nan)


def nav_controller_output(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    tq = s.target_euler_ned_rad
    p, t = s.p_ned_m, s.target_p_ned_m
    known = bool(np.all(np.isfinite(t)))
    d = (t - p) if known else np.zeros(3)
    bearing = round(math.degrees(math.atan2(d[1], d[0]))) if known else 0
    return mav.nav_controller_output_encode(
        nav_roll=math.degrees(tq[0]), nav_pitch=math.degrees(tq[1]), nav_bearing=bearing, target_bearing=bearing,
        wp_dist=min(round(math.hypot(d[0], d[1])), UINT16_UNUSED), alt_error=float(-d[2]), aspd_error=0.0,
        xtrack_error=0.0)


def odometry(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """EKF2-style: pose and velocity in LOCAL_NED, covariances NaN except their diagonals."""
    p, v, q, w = s.p_ned_m, s.v_ned_mps, s.q_ned_frd, s.rates_frd_rad_s
    pose = [math.nan] * 21
    vel = [math.nan] * 21
    for k, var in zip((0, 6, 11, 15, 18, 20), (GPS_H_ACC_M**2, GPS_H_ACC_M**2, GPS_V_ACC_M**2, 1e-4, 1e-4, 1e-3)):
        pose[k] = var
        vel[k] = GPS_VEL_ACC_MPS**2 if k < 15 else 1e-4
    return mav.odometry_encode(
        time_usec=s.time_usec, frame_id=M.MAV_FRAME_LOCAL_NED, child_frame_id=M.MAV_FRAME_LOCAL_NED,
        x=float(p[0]), y=float(p[1]), z=float(p[2]), q=[float(c) for c in q], vx=float(v[0]), vy=float(v[1]),
        vz=float(v[2]), rollspeed=float(w[0]), pitchspeed=float(w[1]), yawspeed=float(w[2]), pose_covariance=pose,
        velocity_covariance=vel, reset_counter=0, estimator_type=M.MAV_ESTIMATOR_TYPE_AUTOPILOT, quality=100)


def highres_imu(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    a, w = s.specific_force_frd_mps2, s.rates_frd_rad_s
    mag = rotation_matrix(s.euler_ned_rad).T @ MAG_NED_GAUSS  # NED field seen in body FRD
    press = _pressure_hpa(s.alt_amsl_m)
    return mav.highres_imu_encode(
        time_usec=s.time_usec, xacc=float(a[0]), yacc=float(a[1]), zacc=float(a[2]), xgyro=float(w[0]),
        ygyro=float(w[1]), zgyro=float(w[2]), xmag=float(mag[0]), ymag=float(mag[1]), zmag=float(mag[2]),
        abs_pressure=press, diff_pressure=0.0, pressure_alt=s.alt_amsl_m, temperature=TEMPERATURE_C,
        fields_updated=HIGHRES_FIELDS_ALL, id=0)


def scaled_imu(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """The IMU in SCALED_IMU's units: mg, mrad/s, mgauss, cdegC (PX4's `ScaledIMU` stream)."""
    a, w = s.specific_force_frd_mps2 / 9.80665e-3, s.rates_frd_rad_s * 1e3
    mag = (rotation_matrix(s.euler_ned_rad).T @ MAG_NED_GAUSS) * 1e3
    ax, ay, az = (int(round(x)) for x in a)
    gx, gy, gz = (int(round(x)) for x in w)
    mx, my, mz = (int(round(x)) for x in mag)
    return mav.scaled_imu_encode(time_boot_ms=s.time_boot_ms, xacc=ax, yacc=ay, zacc=az, xgyro=gx, ygyro=gy,
                                 zgyro=gz, xmag=mx, ymag=my, zmag=mz, temperature=round(TEMPERATURE_C * 100))


def flight_information(mav: "M.MAVLink", s: Snapshot, ident: Identity) -> "M.MAVLink_message":
    """PX4's `FlightInformation` stream: arming and takeoff times (UTC us, 0 when not armed / not flown) and a
    flight id (this vehicle: its system id and the arming count)."""
    return mav.flight_information_encode(time_boot_ms=s.time_boot_ms, arming_time_utc=s.arming_time_utc_us,
                                         takeoff_time_utc=s.takeoff_time_utc_us,
                                         flight_uuid=(ident.endpoints.system_id << 32) | s.flight_number)


def scaled_pressure(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    return mav.scaled_pressure_encode(time_boot_ms=s.time_boot_ms, press_abs=_pressure_hpa(s.alt_amsl_m),
                                      press_diff=0.0, temperature=round(TEMPERATURE_C * 100),
                                      temperature_press_diff=0)


def estimator_status(mav: "M.MAVLink", s: Snapshot, ident: Identity) -> "M.MAVLink_message":
    flags = ESTIMATOR_FLAGS if ident.position_estimate else ESTIMATOR_FLAGS & ~POSITION_FLAGS
    return mav.estimator_status_encode(
        time_usec=s.time_usec, flags=flags, vel_ratio=0.1, pos_horiz_ratio=0.1, pos_vert_ratio=0.1,
        mag_ratio=0.1, hagl_ratio=0.0, tas_ratio=0.0, pos_horiz_accuracy=GPS_H_ACC_M, pos_vert_accuracy=GPS_V_ACC_M)


def vibration(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    return mav.vibration_encode(time_usec=s.time_usec, vibration_x=0.0, vibration_y=0.0, vibration_z=0.0,
                                clipping_0=0, clipping_1=0, clipping_2=0)


def rc_channels(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """No RC in the simulation: no channels, RSSI unknown."""
    return mav.rc_channels_encode(s.time_boot_ms, 0, *([UINT16_UNUSED] * 18), RSSI_UNKNOWN)


def servo_output_raw(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """Four motors at the collective thrust (the simulation has no mixer), PX4's disarmed value otherwise."""
    pwm = round(PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * s.target_thrust) if _armed(s) else PWM_DISARMED_US
    outs = [pwm] * MOTORS + [0] * (16 - MOTORS)
    return mav.servo_output_raw_encode(s.time_usec & 0xFFFFFFFF, 0, *outs)


def system_time(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    return mav.system_time_encode(time_unix_usec=s.time_unix_usec, time_boot_ms=s.time_boot_ms)


def timesync(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    """PX4's request on onboard links: tc1 = 0, ts1 = boot time (ns)."""
    return mav.timesync_encode(tc1=0, ts1=s.time_usec * 1000)


def mission_current(mav: "M.MAVLink", s: Snapshot, _: Identity) -> "M.MAVLink_message":
    m = s.mission
    return mav.mission_current_encode(seq=m.seq, total=m.total, mission_state=m.state, mission_mode=m.mode)


SENSOR_ENCODERS: dict[int, Encoder] = {
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: nav_controller_output,
    M.MAVLINK_MSG_ID_ODOMETRY: odometry,
    M.MAVLINK_MSG_ID_HIGHRES_IMU: highres_imu,
    M.MAVLINK_MSG_ID_SCALED_IMU: scaled_imu,
    M.MAVLINK_MSG_ID_FLIGHT_INFORMATION: flight_information,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    M.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    M.MAVLINK_MSG_ID_VIBRATION: vibration,
    M.MAVLINK_MSG_ID_RC_CHANNELS: rc_channels,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_TIMESYNC: timesync,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
}
