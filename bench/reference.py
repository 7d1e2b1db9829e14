"""A fixed reference workload, timed in CPU seconds: the machine's speed at the kind of work a swarm does (the
paper's law for one agent on 3-vectors, and plain Python), so that figures measured on different machines (or
stretches of one VM) compare: divide a CPU figure by it. Measured in the same run as the figures it scales."""
from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from gcs.control.formation import FormationParams, formation_tick
from gcs.scenario import load_scenario

TICKS = 2000
HOME_MS = 300.0  # the reference workload on the 2-core sandbox of docs/benchmarks.md (300-320 ms)


def _law_ticks(sc, n: int) -> None:
    c, veh = sc.control, sc.agents[0].vehicle
    fp = FormationParams(veh.model, c.observer, c.position_gains, c.limits, c.yaw_rad, 1.0 / c.rate_hz)
    p, v, f = np.array([1.0, 2.0, 3.0]), np.zeros(3), np.array(sc.agents[0].offset_m)
    p_hat, v_hat = p.copy(), np.zeros(3)
    nbr, w, z = np.zeros((1, 3)), np.ones(1), np.zeros(3)
    for k in range(n):
        p_hat, v_hat, _, _ = formation_tick(p, v, p_hat, v_hat, f, nbr, nbr, nbr, w, np.array(1.0), z, z,
                                            np.array(True), fp, a_hat=z, nbr_a_hat=nbr, u0=z)


def _python(n: int) -> int:
    total = 0
    for k in range(n):
        total += (k * k) % 7
    return total


def reference_ms(repeat: int = 3) -> float:
    """The median CPU time of the reference workload (ms): TICKS ticks of the law and a Python loop."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "configs" / "square4.yaml")
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        _law_ticks(sc, TICKS)
        _python(200_000)
        times.append((time.process_time() - t0) * 1e3)
    return statistics.median(times)


def scaled(cpu_percent: float, ref_ms: float) -> float:
    """A CPU figure of a machine whose reference took `ref_ms`, as it would be on the sandbox of HOME_MS."""
    return cpu_percent * HOME_MS / ref_ms


if __name__ == "__main__":
    print(f"reference workload: {reference_ms():.0f} ms of CPU")
