"""Virtual-leader trajectories (eq. 5): p0(t), v0(t), u0(t) in world ENU, t in seconds from the start."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class Trajectory(Protocol):
    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p0, v0, u0) at time t >= 0; for t < 0 the leader waits at p0(0) with v0 = u0 = 0."""
        ...


def _before_start(traj: "Trajectory", t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    if t < 0:
        p, _, _ = traj.sample(0.0)
        return p, np.zeros(3), np.zeros(3)
    return None


@dataclass(frozen=True)
class Hold:
    position_m: tuple[float, float, float]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.position_m, dtype=float), np.zeros(3), np.zeros(3)


@dataclass(frozen=True)
class Circle:
    """p0 = c + r [sin(w t + phi), cos(w t + phi), 0]; Sec. IV: c = (0, 0, 3), r = 1, w = 0.5, phi = 0."""

    center_m: tuple[float, float, float] = (0.0, 0.0, 3.0)
    radius_m: float = 1.0
    omega_rad_s: float = 0.5
    phase_rad: float = 0.0

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        early = _before_start(self, t)
        if early is not None:
            return early
        a = self.omega_rad_s * t + self.phase_rad
        r, w = self.radius_m, self.omega_rad_s
        c = np.array(self.center_m, dtype=float)
        p = c + r * np.array([np.sin(a), np.cos(a), 0.0])
        v = r * w * np.array([np.cos(a), -np.sin(a), 0.0])
        u = -r * w * w * np.array([np.sin(a), np.cos(a), 0.0])
        return p, v, u


@dataclass(frozen=True)
class FigureEight:
    """Lemniscate of Gerono: p0 = c + [a sin(w t), a sin(w t) cos(w t), 0]."""

    center_m: tuple[float, float, float] = (0.0, 0.0, 3.0)
    amplitude_m: float = 2.0
    omega_rad_s: float = 0.3

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        early = _before_start(self, t)
        if early is not None:
            return early
        a, w = self.amplitude_m, self.omega_rad_s
        th = w * t
        c = np.array(self.center_m, dtype=float)
        p = c + np.array([a * np.sin(th), 0.5 * a * np.sin(2 * th), 0.0])
        v = np.array([a * w * np.cos(th), a * w * np.cos(2 * th), 0.0])
        u = np.array([-a * w * w * np.sin(th), -2 * a * w * w * np.sin(2 * th), 0.0])
        return p, v, u


@dataclass(frozen=True)
class Waypoints:
    """Straight segments, each a rest-to-rest trapezoidal profile with bounded speed and acceleration."""

    points_m: tuple[tuple[float, float, float], ...]
    max_speed_mps: float = 1.0
    max_accel_mps2: float = 0.5

    def __post_init__(self) -> None:
        if len(self.points_m) < 1:
            raise ValueError("waypoints need at least one point")
        if not (self.max_speed_mps > 0 and self.max_accel_mps2 > 0):
            raise ValueError("waypoints need max_speed_mps > 0 and max_accel_mps2 > 0")

    def _segment_time(self, length: float) -> tuple[float, float, float]:
        """(total time, accel time, peak speed) of one rest-to-rest segment."""
        vmax, amax = self.max_speed_mps, self.max_accel_mps2
        t_acc = vmax / amax
        if length <= vmax * t_acc:  # triangular profile
            t_acc = np.sqrt(length / amax)
            return 2 * t_acc, t_acc, amax * t_acc
        return 2 * t_acc + (length - vmax * t_acc) / vmax, t_acc, vmax

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = [np.array(p, dtype=float) for p in self.points_m]
        if t < 0:
            return pts[0], np.zeros(3), np.zeros(3)
        amax = self.max_accel_mps2
        for a, b in zip(pts[:-1], pts[1:]):
            length = float(np.linalg.norm(b - a))
            if length == 0:
                continue
            total, t_acc, v_peak = self._segment_time(length)
            if t > total:
                t -= total
                continue
            d = (b - a) / length
            if t < t_acc:
                s, sd, sdd = 0.5 * amax * t * t, amax * t, amax
            elif t < total - t_acc:
                s, sd, sdd = 0.5 * amax * t_acc**2 + v_peak * (t - t_acc), v_peak, 0.0
            else:
                tr = total - t
                s, sd, sdd = length - 0.5 * amax * tr * tr, amax * tr, -amax
            return a + s * d, sd * d, sdd * d
        return pts[-1], np.zeros(3), np.zeros(3)
