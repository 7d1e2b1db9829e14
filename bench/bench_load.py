"""Load time of a large generated scenario: a grid of N agents, k-nearest 3 (`gcs scenario new`), as its rule and
with its edges written out as an edge list, `load_scenario` in a fresh process per run (as `gcs up` and `gcs sim`
load it), medians of K, and the YAML stage alone.

    python bench/bench_load.py [--agents 10000] [--repeats 3] [--vs DIR]

--vs DIR: the same loads with the code of another checkout (e.g. a git worktree of an older commit), interleaved
run by run with this one's, so both see the same stretch of the machine. Target (issue 31.5): the 10,000-agent
edge list in <= 1.5 s. Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
TARGET_EDGE_LIST_S = 1.5

# run in the checkout under test: the load, then the YAML stage alone where that checkout has it
ONE_LOAD = """
import sys, time
t0 = time.perf_counter()
from gcs.scenario import load_scenario
t1 = time.perf_counter()
sc = load_scenario(sys.argv[1])
t2 = time.perf_counter()
print(f"{t2 - t1:.4f} {sc.n} {sc.topology.n_edges}")
"""


def write_scenarios(tmp: Path, agents: int) -> tuple[Path, Path]:
    """The rule form (as generated) and the same graph as an edge list."""
    rule = tmp / f"grid{agents}.yaml"
    subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", str(agents), "--shape", "grid",
                    "--topology", "k-nearest:3", "-o", str(rule), "--force"], cwd=HERE, check=True,
                   capture_output=True)
    sys.path.insert(0, str(HERE))
    from gcs.scenario import load_scenario

    graph = load_scenario(rule).topology
    lines = [f"    - [{i}, {j}, {w:g}]" for i, j, w in graph.edges()]
    pins = ", ".join(str(a) for a in graph.ids if graph.pin(a))
    text = rule.read_text()
    start = text.index("\ntopology:")
    end = text.index("\n", start + 1)
    edge_list = tmp / f"grid{agents}-edges.yaml"
    edge_list.write_text(text[:start] + f"\ntopology:\n  pins: [{pins}]\n  edges:\n" + "\n".join(lines) + text[end:])
    return rule, edge_list


def load_once(tree: Path, path: Path) -> tuple[float, int, int]:
    out = subprocess.run([sys.executable, "-c", ONE_LOAD, str(path)], cwd=tree, check=True, capture_output=True,
                         text=True).stdout.split()
    return float(out[0]), int(out[1]), int(out[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agents", type=int, default=10_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--vs", type=Path, default=None, metavar="DIR", help="another checkout, measured interleaved")
    args = ap.parse_args()
    trees = {"this": HERE} | ({"vs": args.vs.resolve()} if args.vs else {})
    with tempfile.TemporaryDirectory() as tmp:
        rule, edge_list = write_scenarios(Path(tmp), args.agents)
        times: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.repeats):
            for form, path in (("rule", rule), ("edge list", edge_list)):
                for name, tree in trees.items():
                    seconds, n, edges = load_once(tree, path)
                    times.setdefault((name, form), []).append(seconds)
        print(f"load_scenario, {n} agents, {edges} edges, median of {args.repeats} (each run in a fresh process):")
        for (name, form), runs in times.items():
            med = statistics.median(runs)
            target = (f"  target <= {TARGET_EDGE_LIST_S} s: {'met' if med <= TARGET_EDGE_LIST_S else 'NOT met'}"
                      if form == "edge list" and name == "this" else "")
            print(f"  {name:<4} {form:<9} {med:6.2f} s  (runs: {', '.join(f'{r:.2f}' for r in runs)}){target}")
        if args.vs:
            for form in ("rule", "edge list"):
                ratios = [a / b for a, b in zip(times[("this", form)], times[("vs", form)])]
                print(f"  this / vs, {form}: {statistics.median(ratios):.2f} (pairs: "
                      f"{', '.join(f'{r:.2f}' for r in ratios)})")


if __name__ == "__main__":
    main()
