"""Distributed formation observer (eq. 8, corrected as in eq. 12).

With xi_i = phat_i - f_i (agent i's estimate of the leader position):
  d/dt phat_i = vhat_i - k1 [ sum_j w_ij (xi_i - xi_j) + b_i (xi_i - p0) ]
  d/dt vhat_i =       - k2 [ sum_j w_ij (vhat_i - vhat_j) + b_i (vhat_i - v0) ]
Every array may carry leading batch dimensions (one agent: (3,), a swarm: (N, 3)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ObserverGains:
    k1: float = 30.0
    k2: float = 30.0

    def __post_init__(self) -> None:
        for name in ("k1", "k2"):
            k = getattr(self, name)
            if not (math.isfinite(k) and k > 0):
                raise ValueError(f"observer gain {name} must be a finite number > 0, got {k}")


def disagreement(
    x_self: np.ndarray, x_nbrs: np.ndarray, w_nbrs: np.ndarray, b: np.ndarray, x_leader: np.ndarray
) -> np.ndarray:
    """sum_j w_ij (x_i - x_j) + b_i (x_i - x_0): the bracket of eq. 8.

    x_self (..., 3); x_nbrs (..., K, 3); w_nbrs (..., K); b (...); x_leader (..., 3) or (3,).
    Absent neighbours carry weight 0 (their x values are then ignored, NaN included).
    """
    x_self = np.asarray(x_self, dtype=float)
    w_nbrs = np.asarray(w_nbrs, dtype=float)
    diffs = x_self[..., None, :] - np.asarray(x_nbrs, dtype=float)
    diffs = np.where(w_nbrs[..., None] > 0, diffs, 0.0)
    consensus = np.sum(w_nbrs[..., None] * diffs, axis=-2)
    b = np.asarray(b, dtype=float)
    pinning = np.where(b[..., None] > 0, b[..., None] * (x_self - np.asarray(x_leader, dtype=float)), 0.0)
    return consensus + pinning


def observer_step(
    p_hat: np.ndarray,
    v_hat: np.ndarray,
    offset: np.ndarray,
    nbr_p_hat: np.ndarray,
    nbr_v_hat: np.ndarray,
    nbr_offset: np.ndarray,
    w_nbrs: np.ndarray,
    b: np.ndarray,
    p0: np.ndarray,
    v0: np.ndarray,
    gains: ObserverGains,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One forward-Euler step of eq. 8 (corrected). Returns (phat, vhat) at t + dt."""
    xi = np.asarray(p_hat, dtype=float) - offset
    nbr_xi = np.asarray(nbr_p_hat, dtype=float) - nbr_offset
    p_dot = v_hat - gains.k1 * disagreement(xi, nbr_xi, w_nbrs, b, p0)
    v_dot = -gains.k2 * disagreement(v_hat, nbr_v_hat, w_nbrs, b, v0)
    return p_hat + dt * p_dot, v_hat + dt * v_dot
