"""Per-vehicle safety limits checked on the measured state, and the telemetry watch (no I/O: they tell the
offboard sequencer, which decides)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from gcs.mavlink.px4 import Px4Mode
from gcs.scenario.model import SafetyLimits

if TYPE_CHECKING:
    from .offboard import OffboardSequencer
    from .vehicle_view import VehicleView

STATE_TIMEOUT_S = 0.5  # no position telemetry for this long in flight: stop streaming (outage, or HOLD)
SAFETY_MODE = {"hold": Px4Mode.HOLD, "land": Px4Mode.LAND}


def watch_link(seq: "OffboardSequencer", v: "VehicleView", now: float) -> bool:
    """True while telemetry is fresh. A silent link in flight is an outage (the vehicle fails over on
    its own); a link that carries frames but no position means a vehicle problem: HOLD."""
    age = now - v.state_at if v.state_at is not None else np.inf
    if age <= STATE_TIMEOUT_S:
        return True
    silent = v.frame_at is None or now - v.frame_at > STATE_TIMEOUT_S / 2  # other frames stopped too
    if silent:
        seq.link_lost(now, f"nothing from the vehicle for {age:.1f} s")
    elif seq.engaged:
        seq.request_safety(now, Px4Mode.HOLD, f"no position telemetry for {age:.1f} s")
    return False


def check_limits(seq: "OffboardSequencer", limits: SafetyLimits, v: "VehicleView", now: float) -> None:
    """A breached limit asks the sequencer for the scenario's safety action."""
    if v.p is not None and v.v is not None:
        reason = breach(limits, v.p, v.v, v.eta)
        if reason is not None:
            seq.request_safety(now, SAFETY_MODE[limits.action], reason)


def breach(limits: SafetyLimits, p: np.ndarray, v: np.ndarray, eta: np.ndarray) -> str | None:
    """What limit the measured state breaks, or None (checked every tick: on floats)."""
    vx, vy, vz = v.tolist()
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed > limits.max_speed_mps:
        return f"speed {speed:.1f} m/s above {limits.max_speed_mps:.1f} m/s"
    pos = p.tolist()
    if pos[2] > limits.ceiling_m:
        return f"altitude {pos[2]:.1f} m above the {limits.ceiling_m:.1f} m ceiling"
    lo, hi = limits.geofence_min_m, limits.geofence_max_m
    if any(x < a or x > b for x, a, b in zip(pos, lo, hi)):
        return f"position {[round(x, 2) for x in pos]} outside the geofence {list(lo)}..{list(hi)}"
    phi, theta = float(eta[0]), float(eta[1])
    if math.isfinite(phi) and math.isfinite(theta):
        tilt = math.acos(min(max(math.cos(phi) * math.cos(theta), -1.0), 1.0))
        if tilt > limits.max_tilt_rad:
            return f"tilt {math.degrees(tilt):.0f} deg above {math.degrees(limits.max_tilt_rad):.0f} deg"
    return None


HOVER_ESTIMATE_GAIN = 0.01  # per control tick: a time constant of ~1 s at 100 Hz
HOVER_MAX_SPEED_MPS = 0.3
HOVER_MAX_TILT_RAD = np.radians(5.0)


def hover_thrust_update(estimate: float | None, thrust_sent: float, v: np.ndarray, eta: np.ndarray) -> float | None:
    """Online hover-thrust estimate: in near-hover the thrust that holds the vehicle up is the hover
    thrust (like PX4's hover thrust estimator), projected on the vertical."""
    vx, vy, vz = v.tolist()
    phi, theta = float(eta[0]), float(eta[1])
    if math.sqrt(vx * vx + vy * vy + vz * vz) > HOVER_MAX_SPEED_MPS or not (math.isfinite(phi) and math.isfinite(theta)):
        return estimate
    if max(abs(phi), abs(theta)) > HOVER_MAX_TILT_RAD:
        return estimate
    sample = thrust_sent * (math.cos(phi) * math.cos(theta))
    return sample if estimate is None else estimate + HOVER_ESTIMATE_GAIN * (sample - estimate)
