"""Distributed formation observer: eq. 8 (corrected as in eq. 12) and, beyond the paper, its order-3 form.

With xi_i = phat_i - f_i (agent i's estimate of the leader position) and the bracket of eq. 8
  [x]_i = sum_j w_ij (x_i - x_j) + b_i (x_i - x_0),
  order 2 (eq. 8):  phat' = vhat - k1 [xi]   vhat' =      - k2 [vhat]                        (x_0 = p0, v0)
  order 3:          phat' = vhat - k1 [xi]   vhat' = ahat - k2 [vhat]   ahat' = -k3 [ahat]    (x_0 = p0, v0, u0)
The errors z = (xi - p0, vhat - v0, ahat - u0) stack, agent by agent, into the block-triangular system
  z' = [[-k1 H, I, 0], [0, -k2 H, I], [0, 0, -k3 H]] z - (0, 0, 1 (x) u0')
(order 2: the first two block rows, with input -1 (x) u0). Its eigenvalues are -k_m lam for every
eigenvalue lam of H = L + B, so every k_m > 0 with Assumption 1 (Re lam > 0) makes it exponentially
stable; the steady error then follows the leader's first underived derivative (docs/control.md).

The step is forward Euler on the corrections and exact on the kinematic chain (phat += dt vhat + dt^2/2 ahat,
ahat held over the step), so order 3 tracks a constant-acceleration leader with zero error in discrete time
too; for order 2 (ahat = 0) it is plain forward Euler, as the paper's figures were made. The discrete error
system is block-triangular as well, with eigenvalues 1 - dt k_m lam: it is stable iff |1 - dt k_m lam| < 1,
i.e. k_m < 2 Re(lam) / (|lam|^2 dt) for every lam (k lam_max dt < 2 on a real spectrum); see `gain_bound`.

Every array may carry leading batch dimensions (one agent: (3,), a swarm: (N, 3)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

ObserverOrder = Literal[2, 3]
ORDERS: tuple[int, ...] = (2, 3)


@dataclass(frozen=True)
class ObserverGains:
    k1: float = 30.0
    k2: float = 30.0
    k3: float = 30.0  # order 3 only: the acceleration estimate's consensus gain

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3"):
            k = getattr(self, name)
            if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 0):
                raise ValueError(f"observer gain {name} must be a finite number > 0, got {k}")

    def of_order(self, order: int) -> tuple[float, ...]:
        """The gains an observer of this order uses (k1, k2[, k3])."""
        return (self.k1, self.k2, self.k3)[:order]


class ObserverRates(NamedTuple):
    p_dot: np.ndarray
    v_dot: np.ndarray  # the estimate's acceleration for order 2 (what feed-forward uses)
    a_dot: np.ndarray  # zero for order 2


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


def observer_rates(
    *, p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, offset: np.ndarray,
    nbr_p_hat: np.ndarray, nbr_v_hat: np.ndarray, nbr_a_hat: np.ndarray, nbr_offset: np.ndarray,
    w_nbrs: np.ndarray, b: np.ndarray, p0: np.ndarray, v0: np.ndarray, u0: np.ndarray,
    gains: ObserverGains, order: int,
) -> ObserverRates:
    """(phat', vhat', ahat') of eq. 8 (order 2, ahat and u0 unused) or of the order-3 observer."""
    xi = np.asarray(p_hat, dtype=float) - offset
    nbr_xi = np.asarray(nbr_p_hat, dtype=float) - nbr_offset
    p_dot = v_hat - gains.k1 * disagreement(xi, nbr_xi, w_nbrs, b, p0)
    v_dot = -gains.k2 * disagreement(v_hat, nbr_v_hat, w_nbrs, b, v0)
    if order == 2:
        return ObserverRates(p_dot, v_dot, np.zeros_like(p_dot))
    v_dot = v_dot + a_hat
    return ObserverRates(p_dot, v_dot, -gains.k3 * disagreement(a_hat, nbr_a_hat, w_nbrs, b, u0))


def observer_advance(
    p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, rates: ObserverRates, dt: float, order: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step from the rates: forward Euler, plus dt^2/2 ahat on phat (exact on the chain) for order 3."""
    if order == 2:
        return p_hat + dt * rates.p_dot, v_hat + dt * rates.v_dot, np.zeros_like(rates.a_dot)
    return p_hat + dt * rates.p_dot + (0.5 * dt * dt) * a_hat, v_hat + dt * rates.v_dot, a_hat + dt * rates.a_dot


def observer_step(
    *, p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, offset: np.ndarray,
    nbr_p_hat: np.ndarray, nbr_v_hat: np.ndarray, nbr_a_hat: np.ndarray, nbr_offset: np.ndarray,
    w_nbrs: np.ndarray, b: np.ndarray, p0: np.ndarray, v0: np.ndarray, u0: np.ndarray,
    gains: ObserverGains, dt: float, order: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of the observer. Returns (phat, vhat, ahat) at t + dt (ahat = 0 for order 2)."""
    rates = observer_rates(
        p_hat=p_hat, v_hat=v_hat, a_hat=a_hat, offset=offset, nbr_p_hat=nbr_p_hat, nbr_v_hat=nbr_v_hat,
        nbr_a_hat=nbr_a_hat, nbr_offset=nbr_offset, w_nbrs=w_nbrs, b=b, p0=p0, v0=v0, u0=u0, gains=gains,
        order=order)
    return observer_advance(p_hat, v_hat, a_hat, rates, dt, order)


def gain_bound(h: np.ndarray, dt: float) -> float:
    """The largest uniform gain k for which the discrete observer is stable on H: |1 - dt k lam| < 1 for every
    eigenvalue lam needs k < 2 Re(lam) / (|lam|^2 dt). (0 if some Re lam <= 0: no spanning tree.)"""
    lam = np.linalg.eigvals(np.asarray(h, dtype=float))
    return float(np.min(2.0 * np.maximum(lam.real, 0.0) / (np.abs(lam) ** 2 * dt)))
