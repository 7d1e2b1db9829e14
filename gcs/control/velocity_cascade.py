"""PX4's multicopter position controller (`PositionControl` of mc_pos_control), pure: P on position, PID on
velocity, the acceleration turned into a thrust vector within PX4's limits.

The simulated vehicle's outer loop for every offboard setpoint that is not an attitude (position, velocity,
acceleration, in any combination per axis, as PX4's `trajectory_setpoint` carries them: NaN = that axis is
not controlled at that level). Its thrust vector u_p goes through eq. 19 (`position.attitude_reference`) to
the attitude TSMC (eqs. 20-23) the vehicle already runs. World ENU, SI; PX4's parameter names in comments
(PX4 is NED: its "up" limit is +z here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .position import ThrustLimits, limit_force
from .quadrotor import E3, QuadrotorParams



def _nan3() -> np.ndarray:
    return np.full(3, math.nan)


@dataclass(frozen=True, kw_only=True)
class CascadeGains:
    """PX4's defaults (v1.14-1.16)."""

    xy_pos_p: float = 0.95  # MPC_XY_P, 1/s
    z_pos_p: float = 1.0  # MPC_Z_P
    xy_vel_p: float = 1.8  # MPC_XY_VEL_P_ACC, 1/s
    z_vel_p: float = 4.0  # MPC_Z_VEL_P_ACC
    xy_vel_i: float = 0.4  # MPC_XY_VEL_I_ACC, 1/s^2
    z_vel_i: float = 2.0  # MPC_Z_VEL_I_ACC
    xy_vel_d: float = 0.2  # MPC_XY_VEL_D_ACC (dimensionless: on the measured acceleration)
    z_vel_d: float = 0.0  # MPC_Z_VEL_D_ACC

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")

    def per_axis(self, xy: float, z: float) -> np.ndarray:
        return np.array([xy, xy, z])


@dataclass(frozen=True, kw_only=True)
class CascadeLimits:
    xy_vel_max_mps: float = 12.0  # MPC_XY_VEL_MAX
    z_vel_up_mps: float = 3.0  # MPC_Z_VEL_MAX_UP
    z_vel_down_mps: float = 1.5  # MPC_Z_VEL_MAX_DN
    xy_acc_max_mps2: float = 5.0  # MPC_ACC_HOR_MAX: the horizontal acceleration the velocity loop may ask for
    integral_max_mps2: float = 9.8  # the velocity integral's bound per axis (PX4: one g, its anti-windup cap)
    accel_lowpass_hz: float = 5.0  # MPC_VELD_LP: the D term's low-pass on the measured acceleration

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")


@dataclass(frozen=True, kw_only=True)
class TrajectorySetpoint:
    """What to track, as PX4's `trajectory_setpoint` (ENU here): NaN components are not controlled."""

    position_m: np.ndarray = field(default_factory=_nan3)
    velocity_mps: np.ndarray = field(default_factory=_nan3)  # the feed-forward when a position is set
    acceleration_mps2: np.ndarray = field(default_factory=_nan3)  # feed-forward (or the whole command)
    yaw_rad: float = math.nan  # ENU yaw; NaN: hold the heading (or turn at yaw_rate_rps)
    yaw_rate_rps: float = math.nan

    @property
    def controls_anything(self) -> bool:
        return bool(np.isfinite(self.position_m).any() or np.isfinite(self.velocity_mps).any()
                    or np.isfinite(self.acceleration_mps2).any())


@dataclass(frozen=True, kw_only=True)
class CascadeState:
    """The velocity loop's memory: its integral (m/s^2), the last velocity and the filtered acceleration (the
    D term's)."""

    velocity_integral: np.ndarray = field(default_factory=lambda: np.zeros(3))
    previous_velocity: np.ndarray = field(default_factory=_nan3)
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))


def _zero_nan(x: np.ndarray) -> np.ndarray:
    return np.where(np.isfinite(x), x, 0.0)


def velocity_setpoint(p: np.ndarray, sp: TrajectorySetpoint, gains: CascadeGains,
                      limits: CascadeLimits) -> np.ndarray:
    """PX4 `_positionControl`: v_sp = v_ff + K_p (p_sp - p), axes without a position take the feed-forward
    alone, axes with neither stay NaN (acceleration only); then the horizontal norm and the climb and descent
    rates limited."""
    has_p, has_v = np.isfinite(sp.position_m), np.isfinite(sp.velocity_mps)
    k_p = gains.per_axis(gains.xy_pos_p, gains.z_pos_p)
    v = _zero_nan(sp.velocity_mps) + k_p * _zero_nan(sp.position_m - np.asarray(p, dtype=float))
    v = np.where(has_p | has_v, v, math.nan)
    h = math.hypot(_zero_nan(v[:2])[0], _zero_nan(v[:2])[1])
    if h > limits.xy_vel_max_mps:
        v[:2] = v[:2] * (limits.xy_vel_max_mps / h)
    if math.isfinite(v[2]):
        v[2] = min(max(v[2], -limits.z_vel_down_mps), limits.z_vel_up_mps)
    return v


def acceleration_setpoint(v: np.ndarray, v_sp: np.ndarray, sp: TrajectorySetpoint, state: CascadeState,
                          gains: CascadeGains, limits: CascadeLimits, dt: float) -> tuple[np.ndarray, CascadeState]:
    """PX4 `_velocityControl`: a_sp = a_ff + K_p e_v + K_i int(e_v) - K_d v', e_v = v_sp - v (zero on axes
    without a velocity setpoint); the horizontal part limited (here at MPC_ACC_HOR_MAX: PX4 limits it by the tilt
    alone); the integral bounded and frozen on an axis while the command saturates in the direction it would grow
    (anti-windup; PX4 feeds the saturation back instead)."""
    v = np.asarray(v, dtype=float)
    e_v = _zero_nan(v_sp - v)
    controlled = np.isfinite(v_sp)
    v_dot = state.acceleration
    if dt > 0 and np.isfinite(state.previous_velocity).all():
        blend = 1.0 - math.exp(-2.0 * math.pi * limits.accel_lowpass_hz * dt)
        v_dot = v_dot + blend * ((v - state.previous_velocity) / dt - v_dot)
    k_p = gains.per_axis(gains.xy_vel_p, gains.z_vel_p)
    k_d = gains.per_axis(gains.xy_vel_d, gains.z_vel_d)
    integral = np.where(controlled, state.velocity_integral, 0.0)
    a = _zero_nan(sp.acceleration_mps2) + np.where(controlled, k_p * e_v + integral - k_d * v_dot, 0.0)
    h = math.hypot(a[0], a[1])
    saturated = np.zeros(3, dtype=bool)
    if h > limits.xy_acc_max_mps2:
        a[:2] *= limits.xy_acc_max_mps2 / h
        saturated[:2] = True
    k_i = gains.per_axis(gains.xy_vel_i, gains.z_vel_i)
    grow = k_i * e_v * max(dt, 0.0)
    frozen = saturated & (np.sign(grow) == np.sign(a))
    integral = np.clip(integral + np.where(frozen, 0.0, grow), -limits.integral_max_mps2, limits.integral_max_mps2)
    return a, CascadeState(velocity_integral=np.where(controlled, integral, 0.0), previous_velocity=v.copy(),
                           acceleration=v_dot)


def thrust_vector(a_sp: np.ndarray, v: np.ndarray, model: QuadrotorParams, thrust_limits: ThrustLimits) -> np.ndarray:
    """u_p (N, ENU) that gives a_sp on eq. 2's dynamics (m v' = -m g e3 - J v + u_p), in the tilt cone
    (MPC_TILTMAX_AIR) and thrust range."""
    u_p = model.drag * np.asarray(v, dtype=float) + model.mass_kg * (model.gravity_mps2 * E3 + a_sp)
    return limit_force(u_p, model, thrust_limits)


def cascade_force(*, p: np.ndarray, v: np.ndarray, setpoint: TrajectorySetpoint, state: CascadeState,
                  gains: CascadeGains, limits: CascadeLimits, model: QuadrotorParams, thrust_limits: ThrustLimits,
                  dt: float) -> tuple[np.ndarray, CascadeState]:
    """One step of the cascade: position -> velocity -> acceleration -> u_p, and the state after it."""
    v_sp = velocity_setpoint(p, setpoint, gains, limits)
    a_sp, state = acceleration_setpoint(v, v_sp, setpoint, state, gains, limits, dt)
    return thrust_vector(a_sp, v, model, thrust_limits), state
