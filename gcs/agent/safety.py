"""Per-vehicle safety limits checked on the measured state (pure)."""
from __future__ import annotations

import numpy as np

from gcs.scenario.model import SafetyLimits


def breach(limits: SafetyLimits, p: np.ndarray, v: np.ndarray, eta: np.ndarray) -> str | None:
    """What limit the measured state breaks, or None."""
    speed = float(np.linalg.norm(v))
    if speed > limits.max_speed_mps:
        return f"speed {speed:.1f} m/s above {limits.max_speed_mps:.1f} m/s"
    if p[2] > limits.ceiling_m:
        return f"altitude {p[2]:.1f} m above the {limits.ceiling_m:.1f} m ceiling"
    lo, hi = np.asarray(limits.geofence_min_m), np.asarray(limits.geofence_max_m)
    if np.any(p < lo) or np.any(p > hi):
        return f"position {np.round(p, 2).tolist()} outside the geofence {list(lo)}..{list(hi)}"
    if np.all(np.isfinite(eta[:2])):
        tilt = float(np.arccos(np.clip(np.cos(eta[0]) * np.cos(eta[1]), -1.0, 1.0)))
        if tilt > limits.max_tilt_rad:
            return f"tilt {np.degrees(tilt):.0f} deg above {np.degrees(limits.max_tilt_rad):.0f} deg"
    return None


HOVER_ESTIMATE_GAIN = 0.01  # per control tick: a time constant of ~1 s at 100 Hz
HOVER_MAX_SPEED_MPS = 0.3
HOVER_MAX_TILT_RAD = np.radians(5.0)


def hover_thrust_update(estimate: float | None, thrust_sent: float, v: np.ndarray, eta: np.ndarray) -> float | None:
    """Online hover-thrust estimate: in near-hover the thrust that holds the vehicle up is the hover
    thrust (like PX4's hover thrust estimator), projected on the vertical."""
    if float(np.linalg.norm(v)) > HOVER_MAX_SPEED_MPS or not np.all(np.isfinite(eta[:2])):
        return estimate
    if max(abs(eta[0]), abs(eta[1])) > HOVER_MAX_TILT_RAD:
        return estimate
    sample = thrust_sent * float(np.cos(eta[0]) * np.cos(eta[1]))
    return sample if estimate is None else estimate + HOVER_ESTIMATE_GAIN * (sample - estimate)
