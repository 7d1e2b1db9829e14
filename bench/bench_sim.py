"""Benchmark the offline engine (`gcs sim`): wall time and real-time factor of 30 s of square4
(median of 3, engine alone and with the run directory written), and of an N-agent ring (default 1000).

    python bench/bench_sim.py [--seconds 30] [--repeats 3] [--agents 1000] [--ring-seconds 2] [--profile]

The ring is built in code: agents on a circle of radius N * spacing / 2 pi, offsets f_i = their spawn
offsets, W a ring (agent i hears agent i+1, agent N hears agent 1), b_1 = 1, square4's vehicle and gains.
Targets: 30 s of square4 in <= 1.5 s wall; 1000 agents at >= 0.5x real time.
--profile adds the top functions by own time (cProfile) for both. Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import cProfile
import io
import math
import pstats
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from gcs.control.graph import Graph
from gcs.scenario import AgentSpec, Scenario, ScenarioError
from gcs.scenario.loader import parse_scenario
from gcs.sim.engine import simulate
from gcs.sim.run import run_sim

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "square4.yaml"
RING_SPACING_M = 2.0  # arc length between neighbours on the ring
TARGET_SQUARE4_WALL_S = 1.5
TARGET_RING_RTF = 0.5
PROFILE_TOP = 15
TEMPLATE_AGENTS = 4


def square4_raw() -> dict[str, Any]:
    return yaml.safe_load(CONFIG.read_text())


def ring_raw(n_agents: int, spacing_m: float = RING_SPACING_M) -> dict[str, Any]:
    raw = copy.deepcopy(square4_raw())
    radius = n_agents * spacing_m / (2.0 * math.pi)
    raw["name"] = f"ring{n_agents}"
    raw["agents"] = [
        {"id": i + 1, "offset_m": [radius * math.cos(2 * math.pi * i / n_agents),
                                   radius * math.sin(2 * math.pi * i / n_agents), 0.0]}
        for i in range(n_agents)
    ]
    w = [[0.0] * n_agents for _ in range(n_agents)]
    for i in range(n_agents):
        w[i][(i + 1) % n_agents] = 1.0  # w_{i,i+1} = 1, w_{N,1} = 1
    raw["topology"] = {"W": w, "B": [1.0] + [0.0] * (n_agents - 1)}
    return raw


def ring_scenario(n_agents: int) -> tuple[Scenario, str]:
    """(scenario, how it was built). Parsed from the mapping where the file format can hold the swarm;
    beyond that (MAVLink system ids <= 254, disjoint per-agent port ranges) a small parsed ring supplies
    the vehicle, control and leader specs and the agents and graph are built here, graph validated."""
    raw = ring_raw(n_agents)
    try:
        return parse_scenario(raw, source="<bench>"), "parse_scenario"
    except ScenarioError as exc:
        why = str(exc)
    template = parse_scenario(ring_raw(TEMPLATE_AGENTS), source="<bench>")
    p0_start, _, _ = template.leader.trajectory.sample(0.0)
    vehicle = template.agents[0].vehicle
    agents = tuple(AgentSpec(id=a["id"], offset_m=tuple(a["offset_m"]),
                             spawn_m=(a["offset_m"][0] + p0_start[0], a["offset_m"][1] + p0_start[1], 0.0), vehicle=vehicle)
                   for a in raw["agents"])
    w, b = np.array(raw["topology"]["W"]), np.array(raw["topology"]["B"])
    graph = Graph(w, b, tuple(a.id for a in agents))
    problems = graph.problems()
    if problems:
        raise ValueError(f"ring topology: {[str(p) for p in problems]}")
    scenario = dataclasses.replace(template, name=raw["name"], agents=agents, topology=graph)
    return scenario, f"built in code (parse_scenario refuses it: {why})"


def timed(fn: Callable[[], Any]) -> tuple[float, float]:
    """(wall s, this process's CPU s); CPU time is the steadier figure on a shared machine."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t, time.process_time() - c


def profile(fn: Callable[[], Any], title: str) -> None:
    prof = cProfile.Profile()
    prof.runcall(fn)
    out = io.StringIO()
    pstats.Stats(prof, stream=out).sort_stats("tottime").print_stats(PROFILE_TOP)
    print(f"\n--- cProfile, {title}, top {PROFILE_TOP} by own time ---")
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:6000])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds of square4")
    ap.add_argument("--repeats", type=int, default=3, help="square4 repetitions (median reported)")
    ap.add_argument("--agents", type=int, default=1000, help="agents on the ring")
    ap.add_argument("--ring-seconds", type=float, default=2.0, help="simulated seconds of the ring")
    ap.add_argument("--profile", action="store_true", help="also print the top functions (cProfile)")
    args = ap.parse_args()

    sq = parse_scenario(square4_raw(), source=str(CONFIG))
    engine = [timed(lambda: simulate(sq, args.seconds)) for _ in range(args.repeats)]
    with tempfile.TemporaryDirectory() as tmp:
        full = [timed(lambda: run_sim(sq, args.seconds, Path(tmp) / "run")) for _ in range(args.repeats)]
    print(f"square4, {args.seconds:.0f} s simulated, median of {args.repeats}:")
    for label, runs in (("engine (simulate)", engine), ("gcs sim (engine, CSV, summary)", full)):
        med = statistics.median(w for w, _ in runs)
        cpu = statistics.median(c for _, c in runs)
        print(f"  {label:<31} {med:7.3f} s wall ({cpu:.3f} s CPU)  {args.seconds / med:6.1f}x real time  "
              f"(wall runs: {', '.join(f'{w:.2f}' for w, _ in runs)}; target <= {TARGET_SQUARE4_WALL_S} s: "
              f"{'met' if med <= TARGET_SQUARE4_WALL_S else 'NOT met'})")

    t = time.perf_counter()
    ring, how = ring_scenario(args.agents)
    build_s = time.perf_counter() - t
    ring_wall, ring_cpu = timed(lambda: simulate(ring, args.ring_seconds))
    rtf = args.ring_seconds / ring_wall
    print(f"ring of {args.agents} agents, {args.ring_seconds:.1f} s simulated: {ring_wall:.2f} s wall ({ring_cpu:.2f} s CPU), "
          f"{rtf:.3f}x real time (target >= {TARGET_RING_RTF}x: {'met' if rtf >= TARGET_RING_RTF else 'NOT met'}); "
          f"scenario ready in {build_s:.2f} s")
    print(f"  ring scenario: {how}")

    if args.profile:
        profile(lambda: simulate(sq, min(args.seconds, 5.0)), f"square4 {min(args.seconds, 5.0):.0f} s")
        profile(lambda: simulate(ring, min(args.ring_seconds, 1.0)), f"ring{args.agents} {min(args.ring_seconds, 1.0):.1f} s")


if __name__ == "__main__":
    main()
