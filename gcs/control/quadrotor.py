"""Quadrotor rigid-body dynamics (eqs. 1-4), ENU world / FLU body, SI units.

  p' = v
  v' = -g e3 + (u_T / m) R(eta) e3 - (J / m) v + f_wind / m
  eta' = Gamma(eta) Omega
  I Omega' = -Omega x (I Omega) + tau
R and Gamma are functions of the attitude eta (the printed R(Omega), Gamma(Omega) is a typo).

Each law is written once, over components (the `*_c` functions; floats for one vehicle, arrays for a
batch, see `numerics`). The functions of (..., 3) arrays are adapters: split, call the law, stack.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .frames import wrap_angle
from .numerics import V3, Num, as_num, ns, split3, vec3

E3 = np.array([0.0, 0.0, 1.0])
Trig = tuple[Num, Num, Num, Num, Num, Num]  # see euler_trig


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


class RigidBodyComponents(NamedTuple):
    """RigidBodyState by component: each entry is a float (one vehicle) or an array (a batch)."""

    p: V3
    v: V3
    eta: V3
    omega: V3

    @classmethod
    def from_state(cls, s: RigidBodyState) -> "RigidBodyComponents":
        return cls(split3(s.p), split3(s.v), split3(s.eta), split3(s.omega))

    def to_state(self) -> RigidBodyState:
        return RigidBodyState(vec3(*self.p), vec3(*self.v), vec3(*self.eta), vec3(*self.omega))


def cross_c(a: V3, b: V3) -> V3:
    """a x b."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def euler_trig(eta: V3) -> Trig:
    """(sin phi, cos phi, sin theta, cos theta, sin psi, cos psi): computed once, shared by the laws below."""
    m = ns(eta[0])
    phi, theta, psi = eta
    return m.sin(phi), m.cos(phi), m.sin(theta), m.cos(theta), m.sin(psi), m.cos(psi)


def euler_rates_c(t: Trig, omega: V3) -> V3:
    """eta' = Gamma(eta) Omega for ZYX Euler angles (eq. 1); `t = euler_trig(eta)`."""
    sf, cf, st, ct = t[0], t[1], t[2], t[3]
    p, q, r = omega
    k = sf * q + cf * r
    return p + k * (st / ct), cf * q - sf * r, k / ct


def body_acceleration_for_c(t: Trig, eta_dot: V3, eta_ddot: V3) -> V3:
    """Omega' that realises eta'' exactly: Omega = W(eta) eta', so Omega' = W eta'' + W' eta'; `t = euler_trig(eta)`."""
    sf, cf, st, ct = t[0], t[1], t[2], t[3]
    fd, td, pd = eta_dot
    fdd, tdd, pdd = eta_ddot
    return (
        fdd - st * pdd - ct * td * pd,
        cf * tdd + sf * ct * pdd - sf * fd * td + (cf * ct * fd - sf * st * td) * pd,
        -sf * tdd + cf * ct * pdd - cf * fd * td - (sf * ct * fd + cf * st * td) * pd,
    )


def thrust_axis_c(t: Trig) -> V3:
    """R(eta) e3, the body z axis in the world (eq. 4 divided by u_T); `t = euler_trig(eta)`."""
    sf, cf, st, ct, sp, cp = t
    return cf * cp * st + sf * sp, cf * sp * st - sf * cp, cf * ct


def step_c(
    s: RigidBodyComponents,
    thrust_n: Num,
    torque_nm: V3,
    params: QuadrotorParams,
    dt: float,
    wind_n: V3 | None = None,
    trig: Trig | None = None,
) -> tuple[RigidBodyComponents, Num]:
    """Advance eq. 1 by dt (semi-implicit Euler) with thrust and torque saturation and ground contact.

    Returns (state, on_ground). On the ground (z <= 0 and not climbing) the vehicle rests level.
    `trig`: euler_trig(s.eta), if the caller has it already.
    """
    (px, py, pz), (vx, vy, vz), eta, (wx, wy, wz) = s
    m = ns(px)
    thrust = m.clip(thrust_n, 0.0, params.max_thrust_n)
    lx, ly, lz = params.max_torque_nm
    tx, ty, tz = m.clip(torque_nm[0], -lx, lx), m.clip(torque_nm[1], -ly, ly), m.clip(torque_nm[2], -lz, lz)
    ix, iy, iz = params.inertia_kgm2
    jx, jy, jz = params.drag_ns_per_m
    if trig is None:
        trig = euler_trig(eta)
    nx, ny, nz = thrust_axis_c(trig)
    # eq. 1: m v' = -m g e3 + u_T R e3 - J v + f_wind
    fx, fy, fz = thrust * nx - jx * vx, thrust * ny - jy * vy, thrust * nz - jz * vz
    if wind_n is not None:
        fx, fy, fz = fx + wind_n[0], fy + wind_n[1], fz + wind_n[2]
    inv_m = 1.0 / params.mass_kg
    vx, vy, vz = vx + dt * (fx * inv_m), vy + dt * (fy * inv_m), vz + dt * (fz * inv_m - params.gravity_mps2)
    px, py, pz = px + dt * vx, py + dt * vy, pz + dt * vz
    # eq. 1: I Omega' = -Omega x (I Omega) + tau
    gx, gy, gz = cross_c((wx, wy, wz), (ix * wx, iy * wy, iz * wz))
    wx, wy, wz = wx + dt * ((tx - gx) / ix), wy + dt * ((ty - gy) / iy), wz + dt * ((tz - gz) / iz)
    ex, ey, ez = euler_rates_c(trig, (wx, wy, wz))
    phi, theta, psi = eta[0] + dt * ex, eta[1] + dt * ey, wrap_angle(eta[2] + dt * ez)
    on_ground = pz <= 0.0
    if m.any(on_ground):
        w = m.where
        pz, phi, theta = w(on_ground, 0.0, pz), w(on_ground, 0.0, phi), w(on_ground, 0.0, theta)
        vx, vy, vz = w(on_ground, 0.0, vx), w(on_ground, 0.0, vy), w(on_ground, 0.0, vz)
        wx, wy, wz = w(on_ground, 0.0, wx), w(on_ground, 0.0, wy), w(on_ground, 0.0, wz)
    return RigidBodyComponents((px, py, pz), (vx, vy, vz), (phi, theta, psi), (wx, wy, wz)), on_ground


# The float laws of this module, as `simvehicle.compiled` compiles them.
FLOAT_LAWS = (cross_c, euler_trig, euler_rates_c, body_acceleration_for_c, thrust_axis_c, step_c)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross is slow on 3-vectors)."""
    return vec3(*cross_c(split3(a), split3(b)))


def euler_rates(eta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """eta' = Gamma(eta) Omega for ZYX Euler angles."""
    return vec3(*euler_rates_c(euler_trig(split3(eta)), split3(omega)))


def body_acceleration_for(eta: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray) -> np.ndarray:
    """Omega' that realises eta'' exactly (see `body_acceleration_for_c`)."""
    return vec3(*body_acceleration_for_c(euler_trig(split3(eta)), split3(eta_dot), split3(eta_ddot)))


def thrust_axis(eta: np.ndarray) -> np.ndarray:
    """R(eta) e3, the body z axis in the world (eq. 4 divided by u_T)."""
    return vec3(*thrust_axis_c(euler_trig(split3(eta))))


def step(
    s: RigidBodyState,
    thrust_n: np.ndarray,
    torque_nm: np.ndarray,
    params: QuadrotorParams,
    dt: float,
    wind_n: np.ndarray | None = None,
) -> tuple[RigidBodyState, np.ndarray]:
    """`step_c` on (..., 3) arrays. Returns (state, on_ground)."""
    body, on_ground = step_c(RigidBodyComponents.from_state(s), as_num(thrust_n), split3(torque_nm), params, dt,
                             None if wind_n is None else split3(wind_n))
    return body.to_state(), np.asarray(on_ground)
