"""Vehicle-local NED telemetry <-> the shared ENU swarm frame, at the MAVLink edge.

Each PX4 has its own LOCAL_POSITION_NED origin; the swarm frame places it at `origin_enu_m`
(the vehicle's spawn point in simulation, or its surveyed origin on real hardware).
"""
from __future__ import annotations

import numpy as np

from gcs.control.frames import enu_to_ned, geodetic_to_enu_offset, ned_to_enu

DEG_E7 = 1e7  # GLOBAL_POSITION_INT lat/lon unit
MM_PER_M = 1000.0  # altitude unit
CM_PER_M = 100.0  # velocity unit


def local_ned_to_world(xyz_ned: np.ndarray, vxyz_ned: np.ndarray, origin_enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, v) in the swarm ENU frame from a LOCAL_POSITION_NED sample."""
    return np.asarray(origin_enu_m, dtype=float) + ned_to_enu(xyz_ned), ned_to_enu(vxyz_ned)


def world_to_local_ned(p_enu: np.ndarray, v_enu: np.ndarray, origin_enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of local_ned_to_world: what the vehicle reports as LOCAL_POSITION_NED."""
    return enu_to_ned(np.asarray(p_enu, dtype=float) - origin_enu_m), enu_to_ned(v_enu)


def global_to_world(lat_e7: int, lon_e7: int, alt_mm: int, vel_ned_cms: tuple[int, int, int],
                    reference: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(p, v) in the swarm ENU frame from GLOBAL_POSITION_INT against a geodetic reference (deg, deg, m MSL)."""
    p = geodetic_to_enu_offset(lat_e7 / DEG_E7, lon_e7 / DEG_E7, alt_mm / MM_PER_M, *reference)
    return p, ned_to_enu(np.asarray(vel_ned_cms, dtype=float) / CM_PER_M)

