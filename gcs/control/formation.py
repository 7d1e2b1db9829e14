"""One tick of an agent's formation controller: observer (eq. 8, or its order-3 form) -> position TSMC
(eq. 15, optionally with the estimate's acceleration fed forward) -> thrust and attitude reference (eq. 19).
Pure and batchable: the agent process calls it for one agent, the offline simulator for all agents at once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .observer import ORDERS, ObserverGains, observer_advance, observer_rates
from .position import ThrustLimits, attitude_reference, limit_force, position_force
from .quadrotor import QuadrotorParams
from .tsmc import TsmcGains


@dataclass(frozen=True)
class FormationParams:
    model: QuadrotorParams  # the controller's model of its vehicle (mass, drag, hover thrust)
    observer: ObserverGains
    position_gains: TsmcGains
    limits: ThrustLimits
    yaw_rad: float
    dt: float  # control period (s)
    observer_order: int = 2  # 2: eq. 8; 3: with the leader's acceleration estimated too
    feedforward: bool = False  # the estimate's acceleration as e1'' reference in eq. 15

    def __post_init__(self) -> None:
        if self.observer_order not in ORDERS:
            raise ValueError(f"observer order must be one of {list(ORDERS)}, got {self.observer_order!r}")


@dataclass(frozen=True)
class Setpoint:
    eta_d: np.ndarray  # desired (phi, theta, psi), world ENU / body FLU, rad
    thrust: np.ndarray  # normalised collective thrust in [0, 1]
    force_n: np.ndarray  # u_p after limits, world ENU (N)


def formation_tick(
    *,
    p: np.ndarray,
    v: np.ndarray,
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
    engaged: np.ndarray,
    params: FormationParams,
    lead_s: np.ndarray | float = 0.0,
    a_hat: np.ndarray,
    nbr_a_hat: np.ndarray,
    u0: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Setpoint]:
    """Returns (phat, vhat, ahat, setpoint); ahat stays 0 for order 2, whose inputs a_hat, nbr_a_hat and u0
    are then unused. Until `engaged`, the observer is held at the agent's own position with zero velocity and
    acceleration (the bumpless start of the control notes). With link-delay compensation (p, v) are predicted
    to the instant the setpoint takes effect, `lead_s` after now: the reference is the estimate carried to that
    instant too."""
    order = params.observer_order
    engaged = np.asarray(engaged, dtype=bool)[..., None]
    # An agent that hears neither the leader nor a live in-neighbour holds its slot estimate: extrapolating its
    # last velocity would carry it (and every agent that hears it) away from the formation.
    isolated = ((np.sum(w_nbrs, axis=-1) <= 0.0) & (np.asarray(b, dtype=float) <= 0.0))[..., None]
    p_hat = np.where(engaged, p_hat, p)
    v_hat = np.where(engaged & ~isolated, v_hat, 0.0)
    a_hat = np.where(engaged & ~isolated, a_hat, 0.0) if order == 3 else np.zeros(np.shape(p_hat))
    lead = np.asarray(lead_s, dtype=float)[..., None]
    rates = observer_rates(
        p_hat=p_hat, v_hat=v_hat, a_hat=a_hat, offset=offset, nbr_p_hat=nbr_p_hat, nbr_v_hat=nbr_v_hat,
        nbr_a_hat=nbr_a_hat, nbr_offset=nbr_offset, w_nbrs=w_nbrs, b=b, p0=p0, v0=v0, u0=u0, gains=params.observer,
        order=order)
    # The control law uses the estimate at this tick (eq. 13), then the observer advances (eq. 8).
    p_ref, v_ref = p_hat + lead * v_hat, v_hat
    if order == 3:
        p_ref, v_ref = p_ref + (0.5 * lead * lead) * a_hat, v_ref + lead * a_hat
    # Feed-forward: the reference's acceleration, vhat' (order 2) or ahat (order 3), zero until engaged.
    a_ref = (a_hat if order == 3 else np.where(engaged, rates.v_dot, 0.0)) if params.feedforward else 0.0
    u_p = position_force(p, v, p_ref, v_ref, params.model, params.position_gains, a_ref)
    u_p = limit_force(u_p, params.model, params.limits)
    u_t, eta_d = attitude_reference(u_p, np.full(np.shape(u_p)[:-1], params.yaw_rad))
    thrust = np.minimum(np.maximum(u_t / params.model.max_thrust_n, 0.0), 1.0)
    p_next, v_next, a_next = observer_advance(p_hat, v_hat, a_hat, rates, params.dt, order)
    p_next = np.where(engaged, p_next, p)
    v_next = np.where(engaged, v_next, 0.0)
    a_next = np.where(engaged, a_next, 0.0)
    return p_next, v_next, a_next, Setpoint(eta_d=eta_d, thrust=thrust, force_n=u_p)


def formation_error(p: np.ndarray, offset: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """||p_i - f_i - p0|| over the last axis (Def. 1, eq. 7); with p_hat for p, the observer error."""
    return np.linalg.norm(np.asarray(p, dtype=float) - offset - p0, axis=-1)
