"""Frames and attitude representations, in one place.

Inside Swarmlink: world ENU (x East, y North, z Up), body FLU, as in the paper (gravity -g e3).
On the MAVLink wire: world NED, body FRD. Quaternions are Hamilton, ordered (w, x, y, z),
and rotate body vectors into the world frame (body->world), which is also MAVLink's
ATTITUDE_QUATERNION / SET_ATTITUDE_TARGET convention (FRD->NED).
Euler angles are ZYX (yaw psi, pitch theta, roll phi): R = Rz(psi) Ry(theta) Rx(phi).
The conversions take (..., 3) / (..., 4) arrays; each is written once over components, so a single
vector is converted on plain floats (`numerics`), a batch on arrays.
"""
from __future__ import annotations

import math

import numpy as np

from .numerics import ns, split_last, stack_last

_SQRT1_2 = math.sqrt(0.5)
_PI = math.pi
_TWO_PI = 2.0 * math.pi


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """World vector ENU -> NED: (N, E, D) = (y, x, -z). Self-inverse."""
    x, y, z = split_last(v)
    return stack_last(y, x, -z)


ned_to_enu = enu_to_ned


def flu_to_frd(w: np.ndarray) -> np.ndarray:
    """Body vector (e.g. rates) FLU -> FRD: (p, -q, -r). Self-inverse."""
    p, q, r = split_last(w)
    return stack_last(p, -q, -r)


frd_to_flu = flu_to_frd


def quat_enu_flu_to_ned_frd(q: np.ndarray) -> np.ndarray:
    """Attitude (w,x,y,z) body FLU->ENU  ->  body FRD->NED. Self-inverse.

    q_ned = q_T (x) q_enu (x) q_B with q_T = (0, 1/sqrt2, 1/sqrt2, 0), q_B = (0, 1, 0, 0);
    in closed form ((w+z), (x+y), (x-y), (w-z)) / sqrt2.
    """
    w, x, y, z = split_last(q)
    return stack_last(_SQRT1_2 * (w + z), _SQRT1_2 * (x + y), _SQRT1_2 * (x - y), _SQRT1_2 * (w - z))


quat_ned_frd_to_enu_flu = quat_enu_flu_to_ned_frd


def euler_to_quat(eta: np.ndarray) -> np.ndarray:
    """ZYX Euler (phi, theta, psi) -> quaternion (w, x, y, z)."""
    phi, theta, psi = split_last(eta)
    m = ns(phi)
    hr, hp, hy = 0.5 * phi, 0.5 * theta, 0.5 * psi
    cr, cp, cy = m.cos(hr), m.cos(hp), m.cos(hy)
    sr, sp, sy = m.sin(hr), m.sin(hp), m.sin(hy)
    return stack_last(
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) -> ZYX Euler (phi, theta, psi), each in (-pi, pi]."""
    w, x, y, z = split_last(q)
    m = ns(w)
    phi = m.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    theta = m.asin(m.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    psi = m.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return stack_last(phi, theta, psi)


def euler_enu_to_ned(eta: np.ndarray) -> np.ndarray:
    """ZYX Euler, body FLU in ENU -> body FRD in NED: (phi, -theta, pi/2 - psi). Self-inverse."""
    phi, theta, psi = split_last(eta)
    return stack_last(phi, -theta, wrap_angle(0.5 * math.pi - psi))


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
    return np.moveaxis(np.asarray(rows), (0, 1), (-2, -1))  # (3, 3, ...) -> (..., 3, 3)


def quat_normalised(q: np.ndarray | list[float], tol: float) -> np.ndarray | None:
    """Return q scaled to unit norm if it is 4 finite numbers within `tol` of unit norm, else None."""
    a = np.asarray(q, dtype=float)
    if a.shape != (4,):
        return None
    c = a.tolist()
    n = math.sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3])  # inf or nan if any component is
    if not math.isfinite(n) or abs(n - 1.0) > tol:
        return None
    return np.array([c[0] / n, c[1] / n, c[2] / n, c[3] / n])


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi) (floats or arrays)."""
    return (a + _PI) % _TWO_PI - _PI


# The float laws of this module, as `simvehicle.compiled` compiles them.
FLOAT_LAWS = (wrap_angle,)


def enu_offset_to_geodetic(
    offset_enu_m: np.ndarray, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> tuple[float, float, float]:
    """Small-offset ENU (m) around a geodetic reference -> (lat deg, lon deg, alt m), local tangent plane."""
    east, north, up = (float(c) for c in offset_enu_m)
    lat = lat0_deg + math.degrees(north / _EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(east / (_EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat, lon, alt0_m + up


def geodetic_to_enu_offset(
    lat_deg: float, lon_deg: float, alt_m: float, lat0_deg: float, lon0_deg: float, alt0_m: float
) -> np.ndarray:
    """Inverse of enu_offset_to_geodetic (local tangent plane, small offsets)."""
    north = np.radians(lat_deg - lat0_deg) * _EARTH_RADIUS_M
    east = np.radians(lon_deg - lon0_deg) * _EARTH_RADIUS_M * np.cos(np.radians(lat0_deg))
    return np.array([east, north, alt_m - alt0_m])


_EARTH_RADIUS_M = 6_378_137.0  # WGS-84 equatorial radius
