"""Vehicle-local NED telemetry <-> the shared ENU swarm frame, at the MAVLink edge.

Each PX4 has its own LOCAL_POSITION_NED origin; the swarm frame places it at `origin_enu_m`
(the vehicle's spawn point in simulation, or its surveyed origin on real hardware).
"""
from __future__ import annotations

import numpy as np

from gcs.control.frames import enu_to_ned, ned_to_enu


def local_ned_to_world(xyz_ned: np.ndarray, vxyz_ned: np.ndarray, origin_enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p, v) in the swarm ENU frame from a LOCAL_POSITION_NED sample."""
    return np.asarray(origin_enu_m, dtype=float) + ned_to_enu(xyz_ned), ned_to_enu(vxyz_ned)


def world_to_local_ned(p_enu: np.ndarray, v_enu: np.ndarray, origin_enu_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of local_ned_to_world: what the vehicle reports as LOCAL_POSITION_NED."""
    return enu_to_ned(np.asarray(p_enu, dtype=float) - origin_enu_m), enu_to_ned(v_enu)
