"""Frames and attitude representations, in one place.

Inside Swarmlink: world ENU (x East, y North, z Up), body FLU, as in the paper (gravity -g e3).
On the MAVLink wire: world NED, body FRD. Quaternions are Hamilton, ordered (w, x, y, z),
and rotate body vectors into the world frame (body->world), which is also MAVLink's
ATTITUDE_QUATERNION / SET_ATTITUDE_TARGET convention (FRD->NED).
Euler angles are ZYX (yaw psi, pitch theta, roll phi): R = Rz(psi) Ry(theta) Rx(phi).
"""
from __future__ import annotations

import numpy as np

_SQRT1_2 = np.sqrt(0.5)


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """World vector ENU -> NED: (N, E, D) = (y, x, -z). Self-inverse."""
    v = np.asarray(v, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


ned_to_enu = enu_to_ned


def flu_to_frd(w: np.ndarray) -> np.ndarray:
    """Body vector (e.g. rates) FLU -> FRD: (p, -q, -r). Self-inverse."""
    w = np.asarray(w, dtype=float)
    return np.stack([w[..., 0], -w[..., 1], -w[..., 2]], axis=-1)


frd_to_flu = flu_to_frd


def quat_enu_flu_to_ned_frd(q: np.ndarray) -> np.ndarray:
    """Attitude (w,x,y,z) body FLU->ENU  ->  body FRD->NED. Self-inverse.

    q_ned = q_T (x) q_enu (x) q_B with q_T = (0, 1/sqrt2, 1/sqrt2, 0), q_B = (0, 1, 0, 0);
    in closed form ((w+z), (x+y), (x-y), (w-z)) / sqrt2.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return _SQRT1_2 * np.stack([w + z, x + y, x - y, w - z], axis=-1)


quat_ned_frd_to_enu_flu = quat_enu_flu_to_ned_frd


def euler_to_quat(eta: np.ndarray) -> np.ndarray:
    """ZYX Euler (phi, theta, psi) -> quaternion (w, x, y, z)."""
    eta = np.asarray(eta, dtype=float)
    half = 0.5 * eta
    cr, cp, cy = np.cos(half[..., 0]), np.cos(half[..., 1]), np.cos(half[..., 2])
    sr, sp, sy = np.sin(half[..., 0]), np.sin(half[..., 1]), np.sin(half[..., 2])
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) -> ZYX Euler (phi, theta, psi), each in (-pi, pi]."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    phi = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([phi, theta, psi], axis=-1)


def euler_enu_to_ned(eta: np.ndarray) -> np.ndarray:
    """ZYX Euler, body FLU in ENU -> body FRD in NED: (phi, -theta, pi/2 - psi). Self-inverse."""
    eta = np.asarray(eta, dtype=float)
    return np.stack([eta[..., 0], -eta[..., 1], wrap_angle(0.5 * np.pi - eta[..., 2])], axis=-1)


euler_ned_to_enu = euler_enu_to_ned


def rotation_matrix(eta: np.ndarray) -> np.ndarray:
    """R(eta) = Rz(psi) Ry(theta) Rx(phi), body -> world (eq. 1, corrected to a function of eta)."""
    eta = np.asarray(eta, dtype=float)
    c, s = np.cos(eta), np.sin(eta)
    cf, ct, cp = c[..., 0], c[..., 1], c[..., 2]
    sf, st, sp = s[..., 0], s[..., 1], s[..., 2]
    rows = [
        [cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf],
        [sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf],
        [-st, ct * sf, ct * cf],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def quat_normalised(q: np.ndarray, tol: float) -> np.ndarray | None:
    """Return q scaled to unit norm if it is finite and within `tol` of unit norm, else None."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        return None
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > tol:
        return None
    return q / n


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def enu_offset_to_geodetic(
    offset_enu_m: np.ndarray, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Small-offset ENU (m) around a geodetic reference -> (lat deg, lon deg, alt m), local tangent plane."""
    east, north, up = (float(c) for c in offset_enu_m)
    lat = lat0_deg + np.degrees(north / _EARTH_RADIUS_M)
    lon = lon0_deg + np.degrees(east / (_EARTH_RADIUS_M * np.cos(np.radians(lat0_deg))))
    return float(lat), float(lon), alt0_m + up


def geodetic_to_enu_offset(
    lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> np.ndarray:
    """Inverse of enu_offset_to_geodetic (local tangent plane, small offsets)."""
    north = np.radians(lat_deg - lat0_deg) * _EARTH_RADIUS_M
    east = np.radians(lon_deg - lon0_deg) * _EARTH_RADIUS_M * np.cos(np.radians(lat0_deg))
    return np.array([east, north, alt_m - alt0_m])


_EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius
