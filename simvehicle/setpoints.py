"""Offboard setpoints as PX4's `MavlinkReceiver` accepts them, at the MAVLink edge (NED/FRD in, ENU/FLU out):
SET_ATTITUDE_TARGET (an attitude and thrust, or body rates and thrust), SET_POSITION_TARGET_LOCAL_NED and
SET_POSITION_TARGET_GLOBAL_INT (PX4's `trajectory_setpoint`: NaN = axis not controlled). Pure: a message's fields
in, an accepted setpoint out, or `SetpointRejected` saying why (the server counts it; nothing is applied)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from gcs.control.frames import (
    ned_to_enu,
    quat_ned_frd_to_enu_flu,
    quat_normalised,
    quat_to_euler,
    rotation_matrix,
    wrap_angle,
)
from gcs.control.velocity_cascade import TrajectorySetpoint
from gcs.errors import SwarmlinkError
from gcs.mavlink.px4 import THRUST_BODY_SET, mavlink2

from .mission_flight import Geo

QUAT_NORM_TOL = 1e-3
_ROLL_PITCH_RATE_IGNORE = (
    mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE | mavlink2.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
)


class SetpointRejected(SwarmlinkError, ValueError):
    """An offboard setpoint that must not be applied; the message says why."""


@dataclass(frozen=True)
class AttitudeSetpoint:
    """An accepted offboard attitude setpoint (§3.1): q body FRD -> NED (w, x, y, z), thrust 0..1."""

    q_ned_frd: np.ndarray
    thrust: float
    type_mask: int
    time_s: float
    eta_enu_rad: np.ndarray  # the same attitude as ZYX Euler, body FLU in ENU


@dataclass(frozen=True, kw_only=True)
class TrajectoryCommand:
    """An accepted SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT: what PX4 publishes as `trajectory_setpoint`."""

    setpoint: TrajectorySetpoint
    time_s: float


@dataclass(frozen=True, kw_only=True)
class RateSetpoint:
    """An accepted SET_ATTITUDE_TARGET with the attitude ignored: body rates (FLU, rad/s; NaN yaw = none)."""

    rates_flu_rps: np.ndarray
    thrust: float
    time_s: float


OffboardSetpoint = Union[AttitudeSetpoint, TrajectoryCommand, RateSetpoint]


def parse_attitude_target(type_mask: int, q: object, thrust: float, now: float) -> AttitudeSetpoint:
    """Validate one SET_ATTITUDE_TARGET per PX4 (§3.1, §3.5.1); raise SetpointRejected if unusable."""
    if type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
        rates = (type_mask & _ROLL_PITCH_RATE_IGNORE) == 0
        raise SetpointRejected("the attitude is ignored: body rates (offboard.parse_body_rates)" if rates
                               else "no attitude and no rates")
    if type_mask & mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        raise SetpointRejected("THROTTLE_IGNORE without thrust_body")  # PX4 PR #27627
    if type_mask & THRUST_BODY_SET:
        raise SetpointRejected("thrust_body is not supported (pymavlink's common.xml lacks it)")
    qn = quat_normalised(q, QUAT_NORM_TOL)
    if qn is None:
        raise SetpointRejected(f"quaternion not finite and unit within {QUAT_NORM_TOL}: {list(q)}")  # type: ignore[call-overload]
    if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        raise SetpointRejected(f"thrust {thrust} outside [0, 1]")
    eta = quat_to_euler(quat_ned_frd_to_enu_flu(qn))
    return AttitudeSetpoint(q_ned_frd=qn, thrust=float(thrust), type_mask=int(type_mask), time_s=now, eta_enu_rad=eta)


M = mavlink2
_POS_IGNORE = (M.POSITION_TARGET_TYPEMASK_X_IGNORE, M.POSITION_TARGET_TYPEMASK_Y_IGNORE,
               M.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_VEL_IGNORE = (M.POSITION_TARGET_TYPEMASK_VX_IGNORE, M.POSITION_TARGET_TYPEMASK_VY_IGNORE,
               M.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_ACC_IGNORE = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE, M.POSITION_TARGET_TYPEMASK_AY_IGNORE,
               M.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
GLOBAL_FRAMES = (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def _any_of(bits: tuple[int, int, int]) -> int:
    """The mask of any of an x, y, z triple's ignore bits."""
    return bits[0] | bits[1] | bits[2]


def _masked(values: tuple[float, float, float], bits: tuple[int, int, int], type_mask: int) -> np.ndarray:
    return np.array([math.nan if type_mask & b else float(v) for v, b in zip(values, bits)])


def _yaw_fields(type_mask: int, yaw_ned: float, yaw_rate_ned: float) -> tuple[float, float]:
    """NED heading and rate -> ENU yaw (pi/2 - psi) and rate (-r); NaN where ignored."""
    yaw = math.nan if type_mask & M.POSITION_TARGET_TYPEMASK_YAW_IGNORE else wrap_angle(math.pi / 2 - yaw_ned)
    rate = math.nan if type_mask & M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE else -yaw_rate_ned
    return yaw, rate


def _finished(sp: TrajectorySetpoint, type_mask: int, name: str, now: float) -> TrajectoryCommand:
    if np.isfinite(sp.acceleration_mps2).any() and type_mask & M.POSITION_TARGET_TYPEMASK_FORCE_SET:
        raise SetpointRejected(f"{name} force not supported")
    if not sp.controls_anything:
        raise SetpointRejected(f"{name} invalid")
    given = [np.isfinite(v) for v in (sp.position_m, sp.velocity_mps, sp.acceleration_mps2)]
    if not (given[0] | given[1] | given[2]).all() or any(g[0] != g[1] for g in given):
        # PX4's PositionControl::_inputValid: every axis set at some level, x and y together
        raise SetpointRejected(f"{name}: every axis needs a position, velocity or acceleration, x and y alike")
    for label, v in (("position", sp.position_m), ("velocity", sp.velocity_mps), ("acceleration", sp.acceleration_mps2)):
        if np.isinf(v).any():
            raise SetpointRejected(f"{name}: {label} not finite")
    if math.isinf(sp.yaw_rad) or math.isinf(sp.yaw_rate_rps):
        raise SetpointRejected(f"{name}: yaw not finite")
    return TrajectoryCommand(setpoint=sp, time_s=now)


def parse_local_ned(msg: "M.MAVLink_message", eta_enu_rad: np.ndarray, origin_enu_m: np.ndarray,
                    now: float) -> TrajectoryCommand:
    """SET_POSITION_TARGET_LOCAL_NED as PX4 reads it: MAV_FRAME_LOCAL_NED per axis, positions about the local
    origin (`origin_enu_m`, world ENU: where the vehicle booted); MAV_FRAME_BODY_NED rotates
    velocity and acceleration by the vehicle's attitude (ignored axes count as 0) and ignores the position;
    any other frame is refused."""
    tm, name = int(msg.type_mask), "SET_POSITION_TARGET_LOCAL_NED"
    yaw, yaw_rate = _yaw_fields(tm, msg.yaw, msg.yaw_rate)
    vel, acc = (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz)
    if msg.coordinate_frame == M.MAV_FRAME_LOCAL_NED:
        sp = TrajectorySetpoint(position_m=origin_enu_m + ned_to_enu(_masked((msg.x, msg.y, msg.z), _POS_IGNORE, tm)),
                                velocity_mps=ned_to_enu(_masked(vel, _VEL_IGNORE, tm)),
                                acceleration_mps2=ned_to_enu(_masked(acc, _ACC_IGNORE, tm)),
                                yaw_rad=yaw, yaw_rate_rps=yaw_rate)
    elif msg.coordinate_frame == M.MAV_FRAME_BODY_NED:
        r = rotation_matrix(eta_enu_rad)  # body FLU -> world ENU

        def body(values: tuple[float, float, float], bits: tuple[int, int, int]) -> np.ndarray:
            if tm & _any_of(bits):
                return np.full(3, math.nan)
            frd = np.nan_to_num(_masked(values, bits, tm), nan=0.0)
            return r @ np.array([frd[0], -frd[1], -frd[2]])

        sp = TrajectorySetpoint(velocity_mps=body(vel, _VEL_IGNORE), acceleration_mps2=body(acc, _ACC_IGNORE),
                                yaw_rad=yaw, yaw_rate_rps=yaw_rate)
    else:
        raise SetpointRejected(f"{name} coordinate frame {msg.coordinate_frame} unsupported")
    return _finished(sp, tm, name, now)


def parse_global_int(msg: "M.MAVLink_message", geo: Geo, now: float) -> TrajectoryCommand:
    """SET_POSITION_TARGET_GLOBAL_INT as PX4 reads it: a position only if none of x, y, z is ignored (altitude
    AMSL in MAV_FRAME_GLOBAL_INT, above home in ..._RELATIVE_ALT_INT; terrain frames need a terrain estimate this
    vehicle has not); velocity and acceleration NED."""
    tm, name = int(msg.type_mask), "SET_POSITION_TARGET_GLOBAL_INT"
    position = np.full(3, math.nan)
    if not tm & _any_of(_POS_IGNORE):
        if msg.coordinate_frame not in GLOBAL_FRAMES:
            raise SetpointRejected(f"{name} invalid coordinate frame {msg.coordinate_frame}")
        alt = msg.alt + (geo.home_alt_m if msg.coordinate_frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT else 0.0)
        position = geo.to_enu(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)
    yaw, yaw_rate = _yaw_fields(tm, msg.yaw, msg.yaw_rate)
    sp = TrajectorySetpoint(position_m=np.asarray(position, dtype=float),
                            velocity_mps=ned_to_enu(_masked((msg.vx, msg.vy, msg.vz), _VEL_IGNORE, tm)),
                            acceleration_mps2=ned_to_enu(_masked((msg.afx, msg.afy, msg.afz), _ACC_IGNORE, tm)),
                            yaw_rad=yaw, yaw_rate_rps=yaw_rate)
    return _finished(sp, tm, name, now)


def parse_body_rates(type_mask: int, rates_frd: tuple[float, float, float], thrust: float,
                     now: float) -> RateSetpoint:
    """The body-rate branch of SET_ATTITUDE_TARGET (attitude ignored, roll and pitch rates given)."""
    if type_mask & M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE:
        raise SetpointRejected("body rates without thrust")
    roll, pitch, yaw = (float(r) for r in rates_frd)
    if type_mask & M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE:
        yaw = math.nan
    if not all(math.isfinite(r) for r in (roll, pitch)) or math.isinf(yaw):
        raise SetpointRejected(f"body rates not finite: {rates_frd}")
    if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        raise SetpointRejected(f"thrust {thrust} outside [0, 1]")
    return RateSetpoint(rates_flu_rps=np.array([roll, -pitch, -yaw]), thrust=float(thrust), time_s=now)


