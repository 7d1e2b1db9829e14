"""An agent's safety checks, pure (`now` comes in; they tell the offboard sequencer, which decides):

- the setpoint guard, the last check before every SET_ATTITUDE_TARGET: a finite attitude that makes a unit
  quaternion and a thrust in [0, 1]. A setpoint that fails is never sent: the last good one is repeated in its
  place, and if bad ones persist the agent commands HOLD;
- the vehicle's safety limits, checked on the measured state, and the telemetry watch;
- the online hover-thrust estimate."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from gcs.control.frames import euler_to_quat
from gcs.mavlink.px4 import Px4Mode
from gcs.scenario.model import MAX_YAW_DEG, SafetyLimits

if TYPE_CHECKING:
    from .offboard import OffboardSequencer
    from .vehicle_view import VehicleView

HOLD_AFTER_S = 0.2  # bad setpoints for this long: the vehicle is switched to HOLD
UNIT_TOL = 1e-6


MAX_TILT_AXIS_RAD = math.pi / 2  # eq. 19 never asks for more roll or pitch than this
MAX_YAW_RAD = math.radians(MAX_YAW_DEG)


def attitude_quat(eta_d: np.ndarray, thrust: float) -> np.ndarray | None:
    """The unit quaternion (w, x, y, z, ENU/FLU) of a valid setpoint, None for an invalid one. Checked on floats
    (every setpoint); the quaternion is what the client sends, so it is computed once."""
    phi, theta, psi = eta_d.tolist()
    if not (math.isfinite(phi) and math.isfinite(theta) and math.isfinite(psi) and math.isfinite(thrust)
            and 0.0 <= thrust <= 1.0):
        return None
    if abs(phi) > MAX_TILT_AXIS_RAD or abs(theta) > MAX_TILT_AXIS_RAD or abs(psi) > MAX_YAW_RAD:
        return None
    q = euler_to_quat(eta_d)
    w, x, y, z = q.tolist()
    return q if abs(math.sqrt(w * w + x * x + y * y + z * z) - 1.0) < UNIT_TOL else None


class Checked(NamedTuple):
    eta_d: np.ndarray  # what to send: this setpoint if good, else the last good one (or the fallback)
    thrust: float
    q: np.ndarray  # eta_d as a unit quaternion (w, x, y, z, ENU/FLU)
    bad_s: float  # for how long setpoints have been bad (0: this one is good)


@dataclass
class SetpointGuard:
    fallback: tuple[np.ndarray, float]  # sent before any good setpoint exists (level, minimum thrust)
    refused: int = 0
    _good: Checked | None = None
    _bad_since: float | None = None
    history: list[float] = field(default_factory=list)  # when each bad episode began

    def __post_init__(self) -> None:
        eta, thrust = self.fallback
        q = attitude_quat(np.asarray(eta, dtype=float), thrust)
        if q is None:
            raise ValueError(f"the fallback setpoint {eta!r}, {thrust!r} is not a valid one")
        self._fallback = Checked(np.asarray(eta, dtype=float), float(thrust), q, 0.0)

    def check(self, now: float, eta_d: np.ndarray, thrust: float) -> Checked:
        eta_d = np.asarray(eta_d, dtype=float)
        q = attitude_quat(eta_d, thrust)
        if q is not None:
            self._good, self._bad_since = Checked(eta_d.copy(), float(thrust), q, 0.0), None
            return self._good
        self.refused += 1
        if self._bad_since is None:
            self._bad_since = now
            self.history.append(now)
        return (self._good or self._fallback)._replace(bad_s=now - self._bad_since)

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
