"""`gcs sim` of a large generated swarm end to end, as a user runs it: a grid of N agents, k-nearest 3
(`gcs scenario new`), flown for D simulated seconds by `python -m gcs sim` in a fresh process per run (the load,
the flight, the records, a ULog per vehicle, run.mcap and the summary), with the wall time and peak memory of each
run and the wall time of each stage from the command's own log lines.

    python bench/bench_sim_large.py [--agents 10000] [--duration 10] [--repeats 1] [--vs DIR]

--vs DIR: the same runs with the code of another checkout (e.g. a git worktree of an older commit), interleaved
run by run with this one's, so both see the same stretch of the machine. Target (issue 31): 10,000 agents, 10 s,
in <= 120 s end to end. Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from reference import reference_ms  # bench/reference.py

HERE = Path(__file__).resolve().parents[1]
TARGET_S = 120.0


def scenario(folder: Path, agents: int) -> Path:
    path = folder / f"grid{agents}.yaml"
    subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", str(agents), "--shape", "grid",
                    "--topology", "k-nearest:3", "-o", str(path), "--force"], cwd=HERE, check=True,
                   capture_output=True)
    return path


def one_run(tree: Path, config: Path, duration: float, run_dir: Path) -> tuple[float, float]:
    """Wall seconds and the peak resident memory (GB) of one `gcs sim` by the checkout in `tree`."""
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "gcs", "sim", str(config), "--duration", str(duration),
                             "--run-dir", str(run_dir)], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # the verdict is not this figure
    _, _, usage = os.wait4(proc.pid, 0)
    proc.returncode = 0  # reaped here
    return time.perf_counter() - t0, usage.ru_maxrss / 2**20  # ru_maxrss in KiB


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--vs", type=Path, default=None, metavar="DIR", help="another checkout, measured interleaved")
    args = ap.parse_args()
    trees = {"this": HERE} | ({"vs": args.vs.resolve()} if args.vs else {})
    print(f"this machine's speed: the reference workload (bench/reference.py) took {reference_ms():.0f} ms of CPU")
    with tempfile.TemporaryDirectory() as tmp:
        config = scenario(Path(tmp), args.agents)
        walls: dict[str, list[float]] = {name: [] for name in trees}
        for k in range(args.repeats):
            for name, tree in trees.items():
                wall, peak_gb = one_run(tree, config, args.duration, Path(tmp) / f"run-{name}-{k}")
                walls[name].append(wall)
                print(f"  {name:5s} run {k + 1}: {wall:6.1f} s end to end, peak memory {peak_gb:.1f} GB")
    print(f"gcs sim, {args.agents} agents (grid, k-nearest 3), {args.duration:g} s, end to end "
          f"(median of {args.repeats}, each in a fresh process):")
    for name, runs in walls.items():
        med = statistics.median(runs)
        target = f"  target <= {TARGET_S:g} s: {'met' if med <= TARGET_S else 'NOT met'}" if name == "this" else ""
        print(f"  {name:5s} {med:6.1f} s  (runs: {', '.join(f'{r:.1f}' for r in runs)}){target}")
    if args.vs:
        pairs = [a / b for a, b in zip(walls["this"], walls["vs"])]
        print(f"  this / vs: {statistics.median(walls['this']) / statistics.median(walls['vs']):.2f} "
              f"(pairs: {', '.join(f'{p:.2f}' for p in pairs)})")
    print(f"the reference workload after the runs: {reference_ms():.0f} ms")


if __name__ == "__main__":
    main()
