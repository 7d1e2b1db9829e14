"""Attitude TSMC (eqs. 20-23, corrected) and the attitude command filter.

The paper's model eta'' = F(eta') + I^-1 tau (eq. 20) is the small-angle form of the rigid body.
We enforce the same sliding dynamics on the full body of eq. 1: the TSMC gives the desired Euler
acceleration eta''_des = eta_d'' + e1'', which is mapped exactly through the Euler kinematics to
Omega'_des and then tau = I Omega'_des + Omega x I Omega.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frames import wrap_angle
from .quadrotor import QuadrotorParams, body_acceleration_for, cross, euler_rates
from .tsmc import TsmcGains, tsmc_command


@dataclass(frozen=True)
class CommandFilterParams:
    """Critically damped second-order filter on eta_d that yields eta_d' and eta_d''."""

    natural_freq_rad_s: float = 50.0

    def __post_init__(self) -> None:
        if not self.natural_freq_rad_s > 0:
            raise ValueError(f"command filter natural_freq_rad_s must be > 0, got {self.natural_freq_rad_s}")


def command_filter_step(
    x: np.ndarray, x_dot: np.ndarray, target: np.ndarray, params: CommandFilterParams, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x'' = wn^2 (r - x) - 2 wn x'. Angles: r is taken on the branch nearest x. Returns (x, x', x'')."""
    wn = params.natural_freq_rad_s
    err = wrap_angle(np.asarray(target, dtype=float) - x)
    x_ddot = wn * wn * err - 2.0 * wn * x_dot
    x_dot = x_dot + dt * x_ddot
    return wrap_angle(x + dt * x_dot), x_dot, x_ddot


def attitude_torque(
    eta: np.ndarray,
    omega: np.ndarray,
    eta_d: np.ndarray,
    eta_d_dot: np.ndarray,
    eta_d_ddot: np.ndarray,
    params: QuadrotorParams,
    gains: TsmcGains,
) -> np.ndarray:
    """Body torque (N m, FLU) from eq. 23, corrected, on the exact rigid-body kinematics."""
    eta_dot = euler_rates(eta, omega)
    e1 = wrap_angle(eta - eta_d)  # eq. 21
    e2 = eta_dot - eta_d_dot
    eta_ddot_des = eta_d_ddot + tsmc_command(e1, e2, gains)  # eq. 23: s' = -k1 s - k2 sat(s)
    omega_dot = body_acceleration_for(eta, eta_dot, eta_ddot_des)
    inertia = params.inertia
    return inertia * omega_dot + cross(omega, inertia * omega)
