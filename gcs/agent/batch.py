"""The law of one tick (eqs. 8, 13-15, 19) for one agent or for every agent a host ticks at once.

An agent's tick is split where the paper's math sits: `Agent.prepare` gathers the law's inputs, the law runs
(`solve`), `Agent.complete` sends what it gave. A host of agents (`gcs agent --ids`) solves all of them in one
call of `formation_tick` over arrays, as `gcs sim` does: the same law, vectorised over the agents instead of
once per agent (most of the cost of the law on 3-vectors is numpy's per-call overhead). Agents whose
parameters differ (per-agent observer gains, degraded gains) are solved in groups of equal parameters; the
in-neighbours are padded to the longest list with weight 0, which eq. 8 leaves out.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from gcs.control.formation import FormationParams, Setpoint, formation_tick

from gcs.bus.messages import ESTIMATE_A, ESTIMATE_F, ESTIMATE_P, ESTIMATE_V, ESTIMATE_VALUES

from .neighbours import ExtrapolationLimits, NeighbourInputs, extrapolate_estimates


@dataclass(frozen=True, kw_only=True)
class LawInputs:
    p: np.ndarray  # (3,) the vehicle's state when the setpoint acts (predicted), world ENU
    v: np.ndarray
    p_hat: np.ndarray  # (3,) this agent's estimate at this tick
    v_hat: np.ndarray
    a_hat: np.ndarray
    offset: np.ndarray  # (3,) f_i
    nbr: NeighbourInputs  # (K, 12) the in-neighbours' estimates as received, (K,) weights and stamps
    now_wall: float  # the estimates are carried to this wall time ...
    extrapolation: ExtrapolationLimits  # ... as far as delay compensation carries them
    b: float  # b_i (0 when the leader's sample is stale or the agent is not pinned)
    p0: np.ndarray
    v0: np.ndarray
    u0: np.ndarray
    engaged: bool  # the observer runs (else held at the agent's own position)
    lead_s: float
    params: FormationParams


@dataclass(frozen=True)
class LawOutputs:
    p_hat: np.ndarray  # the estimate one period on (eq. 8)
    v_hat: np.ndarray
    a_hat: np.ndarray
    setpoint: Setpoint


@dataclass(frozen=True, kw_only=True)
class PendingTick:
    """What a tick has gathered before the law, for `Agent.complete`."""

    now: float
    period_ms: float
    wall: float
    engaged: bool  # formation control engaged (OFFBOARD and the synchronised start)
    leader_fresh: bool
    gain_scale: float
    n_fresh: int
    law: LawInputs


def solve(law: LawInputs) -> LawOutputs:
    """One agent's law."""
    n, c = law.nbr, law.extrapolation
    x = extrapolate_estimates(n.x, n.t, law.now_wall, c.back_s, c.covered_s)
    p_hat, v_hat, a_hat, sp = formation_tick(
        p=law.p, v=law.v, p_hat=law.p_hat, v_hat=law.v_hat, offset=law.offset, nbr_p_hat=x[:, ESTIMATE_P],
        nbr_v_hat=x[:, ESTIMATE_V], nbr_offset=x[:, ESTIMATE_F], w_nbrs=n.w, b=np.array(law.b), p0=law.p0,
        v0=law.v0, engaged=np.array(law.engaged), params=law.params, lead_s=law.lead_s, a_hat=law.a_hat,
        nbr_a_hat=x[:, ESTIMATE_A], u0=law.u0)
    _read_only(p_hat, v_hat, a_hat, sp)
    return LawOutputs(p_hat, v_hat, a_hat, sp)


def solve_many(laws: Sequence[LawInputs]) -> list[LawOutputs]:
    """Every agent's law, in groups of equal parameters, each group in one vectorised call."""
    groups: dict[FormationParams, list[int]] = {}
    for i, law in enumerate(laws):
        groups.setdefault(law.params, []).append(i)
    out: list[LawOutputs | None] = [None] * len(laws)
    for params, members in groups.items():
        if len(members) == 1:
            out[members[0]] = solve(laws[members[0]])
            continue
        for i, res in zip(members, _solve_group([laws[i] for i in members], params)):
            out[i] = res
    return [o for o in out if o is not None]


def _solve_group(laws: list[LawInputs], params: FormationParams) -> list[LawOutputs]:
    n, k = len(laws), max(len(law.nbr.w) for law in laws)
    x, w, t = np.zeros((n, k, ESTIMATE_VALUES)), np.zeros((n, k)), np.zeros((n, k))
    for i, law in enumerate(laws):  # each agent's rows in one copy, padded with weight 0 (left out of eq. 8)
        nb = law.nbr
        m = len(nb.w)
        x[i, :m], w[i, :m], t[i, :m] = nb.x, nb.w, nb.t

    def rows(field: Callable[[LawInputs], object]) -> np.ndarray:
        return np.array([field(law) for law in laws], dtype=float)

    x = extrapolate_estimates(x, t, rows(lambda law: law.now_wall)[:, None], rows(lambda law: law.extrapolation.back_s)[:, None],
                        rows(lambda law: law.extrapolation.covered_s)[:, None])
    p_hat, v_hat, a_hat, sp = formation_tick(
        p=rows(lambda law: law.p), v=rows(lambda law: law.v), p_hat=rows(lambda law: law.p_hat),
        v_hat=rows(lambda law: law.v_hat), offset=rows(lambda law: law.offset), nbr_p_hat=x[..., ESTIMATE_P],
        nbr_v_hat=x[..., ESTIMATE_V], nbr_offset=x[..., ESTIMATE_F], w_nbrs=w, b=rows(lambda law: law.b),
        p0=rows(lambda law: law.p0), v0=rows(lambda law: law.v0), engaged=np.array([law.engaged for law in laws]),
        params=params, lead_s=rows(lambda law: law.lead_s), a_hat=rows(lambda law: law.a_hat),
        nbr_a_hat=x[..., ESTIMATE_A], u0=rows(lambda law: law.u0))
    _read_only(p_hat, v_hat, a_hat, sp)  # each agent's outputs are views of these: none can change another's
    return [LawOutputs(p_hat[i], v_hat[i], a_hat[i], Setpoint(sp.eta_d[i], sp.thrust[i], sp.force_n[i]))
            for i in range(n)]


def _read_only(p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, sp: Setpoint) -> None:
    """The law's outputs are values: read-only on every path (one agent's call and a host's)."""
    for out in (p_hat, v_hat, a_hat, sp.eta_d, sp.thrust, sp.force_n):
        if isinstance(out, np.ndarray):
            out.flags.writeable = False
