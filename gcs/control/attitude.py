"""Attitude TSMC (eqs. 20-23, corrected) and the attitude command filter.

The paper's model eta'' = F(eta') + I^-1 tau (eq. 20) is the small-angle form of the rigid body.
We enforce the same sliding dynamics on the full body of eq. 1: the TSMC gives the desired Euler
acceleration eta''_des = eta_d'' + e1'', which is mapped exactly through the Euler kinematics to
Omega'_des and then tau = I Omega'_des + Omega x I Omega.

The laws are written over components (`*_c`, floats or arrays, see `numerics`), each axis called in turn: one
body for one vehicle, a batch and the compiled kernel; the functions of (..., 3) arrays are adapters.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np

from .frames import wrap_angle
from .numerics import V3, Num, ns, split3, vec3
from .quadrotor import QuadrotorParams, Trig, body_acceleration_for_c, cross_c, euler_rates_c, euler_trig
from .tsmc import TsmcGains, tsmc_command

# Default rate limits, like PX4's MC_ROLLRATE_MAX / MC_PITCHRATE_MAX (220 deg/s) and MC_YAWRATE_MAX (200 deg/s).
DEFAULT_MAX_RATE_RAD_S = (math.radians(220.0), math.radians(220.0), math.radians(200.0))
# Share of the torque authority (max_torque / inertia) the filter's eta_d'' may use by default; the rest
# is left to the TSMC feedback and the gyroscopic term.
DEFAULT_ACCEL_AUTHORITY = 0.5


@dataclass(frozen=True)
class CommandFilterParams:
    """Rate- and acceleration-limited second-order filter on eta_d that yields eta_d' and eta_d''.

    Small steps see the critically damped filter x'' = wn^2 (r - x) - 2 wn x' unchanged; large ones
    move at no more than `max_rate_rad_s` and accelerate and brake at no more than `max_accel_rad_s2`
    (per axis, phi, theta, psi), so the feed-forward eta_d'' stays within what the torque can do.
    `max_accel_rad_s2=None` derives it from the vehicle: accel_authority * max_torque / inertia
    (`for_model`; square4's vehicle: 125, 125, 30 rad/s^2).
    """

    natural_freq_rad_s: float = 50.0
    max_rate_rad_s: tuple[float, float, float] = DEFAULT_MAX_RATE_RAD_S
    max_accel_rad_s2: tuple[float, float, float] | None = None
    accel_authority: float = DEFAULT_ACCEL_AUTHORITY

    def __post_init__(self) -> None:
        if not self.natural_freq_rad_s > 0:
            raise ValueError(f"command filter natural_freq_rad_s must be > 0, got {self.natural_freq_rad_s}")
        for name in ("max_rate_rad_s", "max_accel_rad_s2"):
            vals = getattr(self, name)
            if vals is None and name == "max_accel_rad_s2":
                continue
            if len(vals) != 3 or not all(v > 0 for v in vals):
                raise ValueError(f"command filter {name} must be 3 values > 0, got {vals}")
        if not 0 < self.accel_authority <= 1:
            raise ValueError(f"command filter accel_authority must be in (0, 1], got {self.accel_authority}")

    def for_model(self, model: QuadrotorParams) -> CommandFilterParams:
        """These parameters with max_accel_rad_s2 derived from the vehicle's torque authority if unset."""
        if self.max_accel_rad_s2 is not None:
            return self
        accel = tuple(self.accel_authority * t / i for t, i in zip(model.max_torque_nm, model.inertia_kgm2))
        return replace(self, max_accel_rad_s2=accel)


def filter_axis(m: SimpleNamespace, x: Num, x_dot: Num, target: Num, gain: float, edge: float, max_rate: float,
                max_accel: float, dt: float) -> tuple[Num, Num, Num]:
    """One axis of the filter (namespace m): a rate command with a braking curve, tracked under the acceleration limit.

    The rate command is gain * e near the target (gain = wn/2: then x'' = wn^2 e - 2 wn x', the linear
    filter) and sqrt(2 a (|e| - edge/2)) beyond edge = a / gain^2, where both meet with equal slope:
    following it never needs more than a = max_accel to brake. The target is taken on the branch nearest x.
    """
    err = wrap_angle(target - x)
    mag = m.abs(err)
    rate = m.where(mag > edge, m.sqrt(2.0 * max_accel * m.maximum(mag - 0.5 * edge, 0.0)), gain * mag)
    rate = m.copysign(m.minimum(rate, max_rate), err)
    x_ddot = m.clip(4.0 * gain * (rate - x_dot), -max_accel, max_accel)  # 2 wn (rate - x')
    x_dot = x_dot + dt * x_ddot
    return wrap_angle(x + dt * x_dot), x_dot, x_ddot


def command_filter_step_c(x: V3, x_dot: V3, target: V3, params: CommandFilterParams, dt: float
                          ) -> tuple[V3, V3, V3]:
    """Advance the filter by dt, each axis by `filter_axis`; returns (x, x', x''). `params.max_accel_rad_s2`
    must be set (`for_model`)."""
    accels = params.max_accel_rad_s2
    if accels is None:
        raise ValueError("command filter max_accel_rad_s2 is unset: derive it with CommandFilterParams.for_model")
    m = ns(x[0])
    rates = params.max_rate_rad_s
    gain = 0.5 * params.natural_freq_rad_s
    g2 = gain * gain  # each axis brakes beyond the error accel / gain^2 (`filter_axis`)
    f0, d0, a0 = filter_axis(m, x[0], x_dot[0], target[0], gain, accels[0] / g2, rates[0], accels[0], dt)
    f1, d1, a1 = filter_axis(m, x[1], x_dot[1], target[1], gain, accels[1] / g2, rates[1], accels[1], dt)
    f2, d2, a2 = filter_axis(m, x[2], x_dot[2], target[2], gain, accels[2] / g2, rates[2], accels[2], dt)
    return (f0, f1, f2), (d0, d1, d2), (a0, a1, a2)


def attitude_torque_c(eta: V3, omega: V3, eta_d: V3, eta_d_dot: V3, eta_d_ddot: V3,
                      params: QuadrotorParams, gains: TsmcGains, trig: Trig | None = None) -> V3:
    """Body torque (N m, FLU) from eq. 23, corrected, on the exact rigid-body kinematics.
    `trig`: euler_trig(eta), if the caller has it already."""
    if trig is None:
        trig = euler_trig(eta)
    eta_dot = euler_rates_c(trig, omega)
    # eqs. 21-23 per axis: e1 = eta - eta_d (wrapped), e2 = eta' - eta_d'; eta''_des = eta_d'' + e1'', where e1''
    # makes the surface obey s' = -k1 s - k2 sat(s) (`tsmc_command`)
    eta_ddot = (eta_d_ddot[0] + tsmc_command(wrap_angle(eta[0] - eta_d[0]), eta_dot[0] - eta_d_dot[0], gains),
                eta_d_ddot[1] + tsmc_command(wrap_angle(eta[1] - eta_d[1]), eta_dot[1] - eta_d_dot[1], gains),
                eta_d_ddot[2] + tsmc_command(wrap_angle(eta[2] - eta_d[2]), eta_dot[2] - eta_d_dot[2], gains))
    ax, ay, az = body_acceleration_for_c(trig, eta_dot, eta_ddot)  # Omega'_des through the Euler kinematics
    ix, iy, iz = params.inertia_kgm2
    wx, wy, wz = omega
    # eq. 1 solved for tau: tau = I Omega' + Omega x (I Omega)
    gx, gy, gz = cross_c(omega, (ix * wx, iy * wy, iz * wz))
    return ix * ax + gx, iy * ay + gy, iz * az + gz


# The float laws of this module, as `simvehicle.compiled` compiles them (with what they call of the other modules').
FLOAT_LAWS = (filter_axis, command_filter_step_c, attitude_torque_c)


def command_filter_step(
    x: np.ndarray, x_dot: np.ndarray, target: np.ndarray, params: CommandFilterParams, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`command_filter_step_c` on (..., 3) arrays. Returns (x, x', x'')."""
    out = command_filter_step_c(split3(x), split3(x_dot), split3(target), params, dt)
    return vec3(*out[0]), vec3(*out[1]), vec3(*out[2])


def attitude_torque(
    eta: np.ndarray,
    omega: np.ndarray,
    eta_d: np.ndarray,
    eta_d_dot: np.ndarray,
    eta_d_ddot: np.ndarray,
    params: QuadrotorParams,
    gains: TsmcGains,
) -> np.ndarray:
    """`attitude_torque_c` on (..., 3) arrays: body torque (N m, FLU), eq. 23 corrected."""
    return vec3(*attitude_torque_c(split3(eta), split3(omega), split3(eta_d), split3(eta_d_dot), split3(eta_d_ddot),
                                   params, gains))
