"""Quadrotor rigid-body dynamics (eqs. 1-4), ENU world / FLU body, SI units.

  p' = v
  v' = -g e3 + (u_T / m) R(eta) e3 - (J / m) v + f_wind / m
  eta' = Gamma(eta) Omega
  I Omega' = -Omega x (I Omega) + tau
R and Gamma are functions of the attitude eta (the printed R(Omega), Gamma(Omega) is a typo).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class QuadrotorParams:
    mass_kg: float = 1.7
    drag_ns_per_m: tuple[float, float, float] = (5.67e-4, 5.67e-4, 5.67e-4)  # J, eq. 1
    inertia_kgm2: tuple[float, float, float] = (4.0e-3, 4.0e-3, 8.4e-3)  # I, eq. 1
    gravity_mps2: float = 9.8
    hover_thrust: float = 0.5  # normalised thrust that balances m g (like PX4's MPC_THR_HOVER)
    max_torque_nm: tuple[float, float, float] = (1.0, 1.0, 0.5)

    def __post_init__(self) -> None:
        if not self.mass_kg > 0:
            raise ValueError(f"mass_kg must be > 0, got {self.mass_kg}")
        if not self.gravity_mps2 > 0:
            raise ValueError(f"gravity_mps2 must be > 0, got {self.gravity_mps2}")
        if not 0 < self.hover_thrust < 1:
            raise ValueError(f"hover_thrust must be in (0, 1), got {self.hover_thrust}")
        for name in ("drag_ns_per_m", "inertia_kgm2", "max_torque_nm"):
            vals = getattr(self, name)
            if len(vals) != 3:
                raise ValueError(f"{name} must have 3 values, got {vals}")
        if any(v < 0 for v in self.drag_ns_per_m):
            raise ValueError(f"drag_ns_per_m must be >= 0, got {self.drag_ns_per_m}")
        if any(not v > 0 for v in self.inertia_kgm2 + self.max_torque_nm):
            raise ValueError("inertia_kgm2 and max_torque_nm must be > 0")

    @cached_property
    def max_thrust_n(self) -> float:
        """Thrust at normalised command 1: F_max = m g / T_hover."""
        return self.mass_kg * self.gravity_mps2 / self.hover_thrust

    @cached_property
    def drag(self) -> np.ndarray:
        return np.asarray(self.drag_ns_per_m, dtype=float)

    @cached_property
    def inertia(self) -> np.ndarray:
        return np.asarray(self.inertia_kgm2, dtype=float)

    @cached_property
    def max_torque(self) -> np.ndarray:
        return np.asarray(self.max_torque_nm, dtype=float)


@dataclass(frozen=True)
class RigidBodyState:
    """p, v (world ENU, m and m/s), eta = (phi, theta, psi) ZYX (rad), omega body FLU rates (rad/s)."""

    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    eta: np.ndarray = field(default_factory=lambda: np.zeros(3))
    omega: np.ndarray = field(default_factory=lambda: np.zeros(3))


def vec3(a, b, c) -> np.ndarray:
    """Stack three components of equal shape into (..., 3) (cheaper than np.stack on small arrays)."""
    out = np.empty(np.shape(a) + (3,))
    out[..., 0], out[..., 1], out[..., 2] = a, b, c
    return out


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross is slow on 3-vectors)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return vec3(a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0)


def euler_rates(eta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """eta' = Gamma(eta) Omega for ZYX Euler angles."""
    s, c = np.sin(eta), np.cos(eta)
    sf, cf, ct = s[..., 0], c[..., 0], c[..., 1]
    tt = s[..., 1] / ct
    p, q, r = omega[..., 0], omega[..., 1], omega[..., 2]
    k = sf * q + cf * r
    return vec3(p + k * tt, cf * q - sf * r, k / ct)


def body_acceleration_for(eta: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray) -> np.ndarray:
    """Omega' that realises eta'' exactly: Omega = W(eta) eta', so Omega' = W eta'' + W' eta'."""
    s, c = np.sin(eta), np.cos(eta)
    sf, cf, st, ct = s[..., 0], c[..., 0], s[..., 1], c[..., 1]
    fd, td, pd = eta_dot[..., 0], eta_dot[..., 1], eta_dot[..., 2]
    fdd, tdd, pdd = eta_ddot[..., 0], eta_ddot[..., 1], eta_ddot[..., 2]
    return vec3(
        fdd - st * pdd - ct * td * pd,
        cf * tdd + sf * ct * pdd - sf * fd * td + (cf * ct * fd - sf * st * td) * pd,
        -sf * tdd + cf * ct * pdd - cf * fd * td - (sf * ct * fd + cf * st * td) * pd,
    )


def thrust_axis(eta: np.ndarray) -> np.ndarray:
    """R(eta) e3, the body z axis in the world (eq. 4 divided by u_T)."""
    s, c = np.sin(eta), np.cos(eta)
    sf, cf, st, ct, sp, cp = s[..., 0], c[..., 0], s[..., 1], c[..., 1], s[..., 2], c[..., 2]
    return vec3(cf * cp * st + sf * sp, cf * sp * st - sf * cp, cf * ct)


def step(
    s: RigidBodyState,
    thrust_n: np.ndarray,
    torque_nm: np.ndarray,
    params: QuadrotorParams,
    dt: float,
    wind_n: np.ndarray | None = None,
) -> tuple[RigidBodyState, np.ndarray]:
    """Advance eq. 1 by dt (semi-implicit Euler) with thrust and torque saturation and ground contact.

    Returns (state, on_ground). On the ground (z <= 0 and not climbing) the vehicle rests level.
    """
    thrust = np.minimum(np.maximum(thrust_n, 0.0), params.max_thrust_n)
    torque = np.minimum(np.maximum(torque_nm, -params.max_torque), params.max_torque)
    inertia = params.inertia
    force = thrust[..., None] * thrust_axis(s.eta) - params.drag * s.v
    if wind_n is not None:
        force = force + wind_n
    accel = force * (1.0 / params.mass_kg)
    accel[..., 2] -= params.gravity_mps2
    omega_dot = (torque - cross(s.omega, inertia * s.omega)) / inertia
    v = s.v + dt * accel
    p = s.p + dt * v
    omega = s.omega + dt * omega_dot
    eta = s.eta + dt * euler_rates(s.eta, omega)
    eta[..., 2] = (eta[..., 2] + np.pi) % (2 * np.pi) - np.pi
    on_ground = p[..., 2] <= 0.0
    if on_ground.any():
        g = on_ground[..., None]
        p = np.where(g, p * np.array([1.0, 1.0, 0.0]), p)
        v = np.where(g, 0.0, v)
        omega = np.where(g, 0.0, omega)
        eta = np.where(g, eta * np.array([0.0, 0.0, 1.0]), eta)
    return RigidBodyState(p, v, eta, omega), on_ground
