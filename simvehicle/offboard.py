"""Offboard setpoints that are not an attitude, as PX4's `MavlinkReceiver` takes them
(`handle_message_set_position_target_local_ned`, `..._global_int`, the body-rate branch of
`handle_message_set_attitude_target`), and the outer loop that flies them. Pure; NED/FRD stays at this edge.

A position, velocity or acceleration setpoint becomes PX4's `trajectory_setpoint` (NaN = axis not controlled),
flown by PX4's position cascade (`gcs.control.velocity_cascade`) whose thrust vector goes through eq. 19 to
the attitude TSMC. A body-rate setpoint moves the attitude reference at those rates (the inner loop tracks
attitudes), held inside the tilt limit.
"""
from __future__ import annotations

import math
import numpy as np

from gcs.control.frames import geodetic_to_enu_offset, ned_to_enu, rotation_matrix, wrap_angle
from gcs.control.position import attitude_reference
from gcs.control.quadrotor import RigidBodyState, euler_rates
from gcs.control.velocity_cascade import CascadeState, TrajectorySetpoint, cascade_force
from gcs.mavlink.px4 import mavlink2

from .autopilot import AutopilotParams, InnerCommand
from .mission_flight import Geo
from .state import Behaviour, RateSetpoint, SetpointRejected, TrajectoryCommand

M = mavlink2
_POS_IGNORE = (M.POSITION_TARGET_TYPEMASK_X_IGNORE, M.POSITION_TARGET_TYPEMASK_Y_IGNORE,
               M.POSITION_TARGET_TYPEMASK_Z_IGNORE)
_VEL_IGNORE = (M.POSITION_TARGET_TYPEMASK_VX_IGNORE, M.POSITION_TARGET_TYPEMASK_VY_IGNORE,
               M.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
_ACC_IGNORE = (M.POSITION_TARGET_TYPEMASK_AX_IGNORE, M.POSITION_TARGET_TYPEMASK_AY_IGNORE,
               M.POSITION_TARGET_TYPEMASK_AZ_IGNORE)
_ANY = lambda bits: bits[0] | bits[1] | bits[2]  # noqa: E731
GLOBAL_FRAMES = (M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
MAX_DT_S = 0.1  # a longer gap between two outer-loop steps integrates as this much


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
            if tm & _ANY(bits):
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
    if not tm & _ANY(_POS_IGNORE):
        if msg.coordinate_frame not in GLOBAL_FRAMES:
            raise SetpointRejected(f"{name} invalid coordinate frame {msg.coordinate_frame}")
        alt = msg.alt + (geo.home_alt_m if msg.coordinate_frame == M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT else 0.0)
        position = geodetic_to_enu_offset(msg.lat_int / 1e7, msg.lon_int / 1e7, alt, geo.lat0_deg, geo.lon0_deg,
                                          geo.alt0_m)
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


class OffboardTracker:
    """What the inner loop tracks for a trajectory or rate setpoint, stepped at the autopilot's rate. Keeps the
    cascade's state, the yaw held (the heading at the start, or integrated from a yaw rate) and the attitude
    reference a rate setpoint moves; starts afresh whenever the kind of setpoint changes."""

    def __init__(self) -> None:
        self.reset()

    def stop(self) -> None:
        """No trajectory or rate setpoint is flown now (cheap when none was)."""
        if self._kind is not None:
            self.reset()

    def reset(self) -> None:
        self._kind: type | None = None
        self._state = CascadeState()
        self._t: float | None = None
        self._yaw = 0.0
        self._eta_ref = np.zeros(3)

    def command(self, sp: TrajectoryCommand | RateSetpoint, body: RigidBodyState, now: float,
                params: AutopilotParams, behaviour: Behaviour) -> InnerCommand:
        if type(sp) is not self._kind:
            self.reset()
            self._kind, self._yaw, self._eta_ref = type(sp), float(body.eta[2]), np.array(body.eta, dtype=float)
        dt = 0.0 if self._t is None else min(max(now - self._t, 0.0), MAX_DT_S)
        self._t = now
        if isinstance(sp, RateSetpoint):
            rates = np.nan_to_num(sp.rates_flu_rps, nan=0.0)
            eta = self._eta_ref + euler_rates(self._eta_ref, rates) * dt
            tilt = params.limits.max_tilt_rad
            eta[:2] = np.clip(eta[:2], -tilt, tilt)
            eta[2] = wrap_angle(eta[2])
            self._eta_ref = eta
            return InnerCommand(eta.copy(), sp.thrust * params.model.max_thrust_n)
        ts = sp.setpoint
        if math.isfinite(ts.yaw_rad):
            self._yaw = ts.yaw_rad
        elif math.isfinite(ts.yaw_rate_rps):
            self._yaw = float(wrap_angle(self._yaw + ts.yaw_rate_rps * dt))
        u_p, self._state = cascade_force(p=body.p, v=body.v, setpoint=ts, state=self._state,
                                         gains=behaviour.cascade_gains, limits=behaviour.cascade_limits,
                                         model=params.model, thrust_limits=params.limits, dt=dt)
        u_t, eta_d = attitude_reference(u_p, np.float64(self._yaw))
        return InnerCommand(eta_d, float(u_t))
