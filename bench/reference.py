"""A fixed reference workload, timed in CPU seconds: the machine's speed at the kind of work a swarm does (the
paper's law for one agent on 3-vectors, and plain Python), so that figures measured on different machines (or
stretches of one VM) compare: divide a CPU figure by it. Measured in the same run as the figures it scales. The
workload is `gcs.sim.cost_model`'s, the one `gcs up` measures before a large real-time flight."""
from __future__ import annotations

from pathlib import Path

from gcs.scenario import load_scenario
from gcs.sim import cost_model

HOME_MS = cost_model.HOME_REFERENCE_MS  # the reference workload on the 2-core sandbox of docs/benchmarks.md


def reference_ms(repeat: int = 3) -> float:
    """The median CPU time of the reference workload (ms): its ticks of the law and its Python loop."""
    sc = load_scenario(Path(__file__).resolve().parents[1] / "configs" / "square4.yaml")
    return cost_model.reference_ms(sc, repeat)


def scaled(cpu_percent: float, ref_ms: float) -> float:
    """A CPU figure of a machine whose reference took `ref_ms`, as it would be on the sandbox of HOME_MS."""
    return cpu_percent * HOME_MS / ref_ms


if __name__ == "__main__":
    print(f"reference workload: {reference_ms():.0f} ms of CPU")
