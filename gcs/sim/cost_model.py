"""Whether this machine can fly a swarm in real time, before anything starts: the machine's speed on a fixed
reference workload (the paper's law for one agent on 3-vectors, and plain Python: the kind of work a swarm does),
times what an agent and its simulated vehicle cost on the machine the project measures on, against the cores.

The per-agent cost and the share of the cores that still keeps real time are figures of `bench/bench_scale.py`
on that machine (docs/benchmarks.md): 32 hosted agents with their vehicles take 3.7-3.9 % of a core each there and
keep real time; the same code on a 1.6x slower machine (1.7-2.2 cores of 2) skips ticks.
"""
from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from gcs.control.formation import FormationParams, formation_tick
from gcs.errors import InputError
from gcs.scenario.model import Scenario

TICKS = 2000  # of the law, with a Python loop of PYTHON_STEPS: the reference workload
PYTHON_STEPS = 200_000
HOME_REFERENCE_MS = 300.0  # the reference workload on the machine of docs/benchmarks.md (300-320 ms)
HOME_CORE_PER_AGENT = 0.038  # an agent and its simulated vehicle there, hosted, at N = 32 (bench_scale)
AGENT_SHARE = 0.6  # of that, the agent's (external vehicles cost their own machine)
REAL_TIME_SHARE = 0.75  # of the cores: above it the loops skip ticks
CHECKED_FROM = 9  # agents: smaller swarms fly on any machine that runs the tests


def _law_ticks(sc: Scenario, n: int) -> None:
    c, veh = sc.control, sc.agents[0].vehicle
    fp = FormationParams(veh.model, c.observer, c.position_gains, c.limits, c.yaw_rad, 1.0 / c.rate_hz)
    p, v, f = np.array([1.0, 2.0, 3.0]), np.zeros(3), np.array(sc.agents[0].offset_m)
    p_hat, v_hat = p.copy(), np.zeros(3)
    nbr, w, z = np.zeros((1, 3)), np.ones(1), np.zeros(3)
    for _ in range(n):
        p_hat, v_hat, _, _ = formation_tick(
            p=p, v=v, p_hat=p_hat, v_hat=v_hat, offset=f, nbr_p_hat=nbr, nbr_v_hat=nbr, nbr_offset=nbr, w_nbrs=w,
            b=np.array(1.0), p0=z, v0=z, engaged=np.array(True), params=fp, a_hat=z, nbr_a_hat=nbr, u0=z)


def _python(n: int) -> int:
    total = 0
    for k in range(n):
        total += (k * k) % 7
    return total


def reference_ms(sc: Scenario, repeat: int = 3, fraction: float = 1.0) -> float:
    """The median CPU time (ms) of the reference workload, run `repeat` times; `fraction` < 1 runs that part of it
    and scales the time up (a quicker, noisier figure)."""
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        _law_ticks(sc, max(1, round(TICKS * fraction)))
        _python(max(1, round(PYTHON_STEPS * fraction)))
        times.append((time.process_time() - t0) * 1e3 / fraction)
    return statistics.median(times)


@dataclass(frozen=True, kw_only=True)
class CostEstimate:
    agents: int
    vehicles: int  # simulated here
    cores: int
    reference_ms: float

    @property
    def speed(self) -> float:
        """This machine's time for the reference workload over the home machine's (> 1: slower)."""
        return self.reference_ms / HOME_REFERENCE_MS

    @property
    def cores_needed(self) -> float:
        per_agent = HOME_CORE_PER_AGENT * (AGENT_SHARE + (1 - AGENT_SHARE) * (self.vehicles / max(self.agents, 1)))
        return self.agents * per_agent * self.speed

    @property
    def holds(self) -> bool:
        return self.agents < CHECKED_FROM or self.cores_needed <= REAL_TIME_SHARE * self.cores

    def largest(self) -> int:
        """The most agents (with their vehicles) this machine keeps in real time, by the model."""
        per_agent = self.cores_needed / max(self.agents, 1)
        return max(CHECKED_FROM - 1, math.floor(REAL_TIME_SHARE * self.cores / per_agent)) if per_agent > 0 else 0

    def refusal(self) -> str:
        return (f"{self.agents} agents need about {self.cores_needed:.1f} of this machine's {self.cores} cores in real "
                f"time (its reference workload took {self.reference_ms:.0f} ms, {self.speed:.2f}x the measured "
                f"machine's; real time holds up to {REAL_TIME_SHARE:.0%} of the cores): it keeps about "
                f"{self.largest()} in real time. Fly with --lockstep, fewer agents, or --force to try anyway")


def check_capacity(sc: Scenario, agents: int, *, force: bool, cores: int, measure=None) -> CostEstimate | None:
    """Refuse (InputError, exit 2) a real-time flight of `agents` this machine cannot hold, unless `force`; the
    estimate, or None when nothing was measured (lockstep, forced, a small swarm)."""
    if sc.sim.lockstep or force or agents < CHECKED_FROM:
        return None
    vehicles = agents if sc.sim.vehicles == "simulated" else 0
    ref = (measure or reference_ms)(sc, repeat=3, fraction=0.25)
    est = CostEstimate(agents=agents, vehicles=vehicles, cores=cores, reference_ms=ref)
    if not est.holds:
        raise InputError(est.refusal())
    return est
