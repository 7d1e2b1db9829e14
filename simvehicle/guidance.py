"""What the navigator hands the vehicle's position controller in the auto modes (MISSION, RTL, a HOLD that
goes somewhere, ORBIT): a reference point, its velocity and a heading, and the one way a reference moves toward
a goal, at the largest speed inside the horizontal, climb and descent limits. Pure."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, kw_only=True)
class Speeds:
    """The navigator's speeds now (MPC_XY_CRUISE or the last DO_CHANGE_SPEED, MPC_Z_V_AUTO_UP/DN)."""

    cruise_mps: float
    climb_mps: float
    descent_mps: float


@dataclass(frozen=True)
class Guidance:
    p_ref: np.ndarray  # world ENU, m
    v_ref: np.ndarray  # m/s
    yaw_rad: float | None  # None: keep the heading


def advance_reference(ref: np.ndarray, goal: np.ndarray, dt: float, horiz_mps: float, up_mps: float,
                      down_mps: float) -> tuple[np.ndarray, np.ndarray]:
    """(the reference after dt, its velocity): along the straight line to the goal, at the largest speed whose
    horizontal part is <= horiz_mps and vertical part <= up_mps climbing or down_mps descending; at the goal
    once it would pass it."""
    d = goal - ref
    dist = float(np.linalg.norm(d))
    if dist < 1e-9:
        return goal.copy(), np.zeros(3)
    u = d / dist
    limits = [horiz_mps / math.hypot(u[0], u[1]) if math.hypot(u[0], u[1]) > 1e-9 else math.inf]
    if abs(u[2]) > 1e-9:
        limits.append((up_mps if u[2] > 0 else down_mps) / abs(u[2]))
    speed = min(limits)
    step = speed * dt
    if step >= dist:
        return goal.copy(), np.zeros(3)
    return ref + u * step, u * speed
