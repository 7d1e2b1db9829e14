"""Position TSMC (eqs. 13-15, corrected) and the thrust / attitude reference (eq. 19)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .numerics import vec3
from .quadrotor import E3, QuadrotorParams
from .tsmc import TsmcGains, tsmc_command


@dataclass(frozen=True)
class ThrustLimits:
    max_tilt_rad: float = np.radians(35.0)
    min_thrust_fraction: float = 0.05  # of F_max, keeps the thrust axis defined
    max_thrust_fraction: float = 0.95  # of F_max, leaves authority for attitude

    def __post_init__(self) -> None:
        if not 0 < self.max_tilt_rad < np.pi / 2:
            raise ValueError(f"max_tilt must be in (0, 90) deg, got {np.degrees(self.max_tilt_rad)}")
        if not 0 <= self.min_thrust_fraction < self.max_thrust_fraction <= 1:
            raise ValueError("thrust fractions need 0 <= min < max <= 1")


def position_force(
    p: np.ndarray,
    v: np.ndarray,
    p_ref: np.ndarray,
    v_ref: np.ndarray,
    params: QuadrotorParams,
    gains: TsmcGains,
    a_ref: np.ndarray | float = 0.0,
) -> np.ndarray:
    """Virtual control u_p (N, world ENU), eq. 15 corrected.

    From eq. 2, m v' = -m g e3 - J v + u_p; with e1 = p - p_ref, e2 = v - v_ref (eq. 13),
    u_p = J v + m (g e3 + v_ref' + e1''), where e1'' is the TSMC command. The paper drops v_ref' (a_ref = 0,
    the default); feed-forward passes the reference's acceleration. Limits apply after (`limit_force`).
    """
    e1 = np.asarray(p, dtype=float) - p_ref
    e2 = np.asarray(v, dtype=float) - v_ref
    return params.drag * v + params.mass_kg * (params.gravity_mps2 * E3 + a_ref + tsmc_command(e1, e2, gains))


def limit_force(u_p: np.ndarray, params: QuadrotorParams, limits: ThrustLimits) -> np.ndarray:
    """Clip u_p to the tilt cone and thrust range, vertical component first."""
    f_max = params.max_thrust_n
    ux, uy = u_p[..., 0], u_p[..., 1]
    uz = np.minimum(np.maximum(u_p[..., 2], limits.min_thrust_fraction * f_max), limits.max_thrust_fraction * f_max)
    h_norm = np.sqrt(ux * ux + uy * uy)
    h_cap = np.minimum(
        uz * np.tan(limits.max_tilt_rad),
        np.sqrt(np.maximum((limits.max_thrust_fraction * f_max) ** 2 - uz * uz, 0.0)),
    )
    scale = np.where(h_norm > h_cap, h_cap / np.maximum(h_norm, 1e-12), 1.0)
    return vec3(ux * scale, uy * scale, uz)


def attitude_reference(u_p: np.ndarray, yaw_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """eq. 19: total thrust u_T and desired Euler angles (phi_d, theta_d, psi_d) that realise u_p."""
    ux, uy, uz = u_p[..., 0], u_p[..., 1], u_p[..., 2]
    u_t = np.sqrt(ux * ux + uy * uy + uz * uz)
    sp, cp = np.sin(yaw_rad), np.cos(yaw_rad)
    phi = np.arcsin(np.minimum(np.maximum((ux * sp - uy * cp) / np.maximum(u_t, 1e-12), -1.0), 1.0))
    theta = np.arctan2(ux * cp + uy * sp, uz)
    return u_t, vec3(phi, theta, yaw_rad)
