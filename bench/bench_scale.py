"""Issue 11: how many agents this machine flies in real time (and in lockstep), on generated bidirectional
rings with every 4th agent pinned (`gcs scenario new`), each a real `gcs up` of real processes.

For each N: CPU per vehicle and per agent (the vehicle hosts' CPU divided by N, the agents' by N), loop
rate, the ticks skipped (a loop that falls more than 5 periods behind skips to now), period p99, state age
p99, settle and steady figures of the worst agent, and pass/fail against the scenario's criteria (at N = 32
also against issue 11's targets, each met or missed); then the largest N that passes. With --lockstep the
same swarms on the shared simulated clock, with the real-time factor and the gap to `gcs sim`. With
--profile, py-spy's top lines of one agent and one vehicle host in flight, and the fraction of their samples in each
stage of a tick (`STAGES`). Prints figures; asserts nothing.

    python bench/bench_scale.py [--sizes 4,8,16,32,64] [--duration 10] [--lockstep] [--profile]
                                [--repeat K] [--vs OTHER_CHECKOUT] [--set KEY=VALUE ...]

`--set` passes scenario overrides to every `gcs up` (and to the `gcs sim` lockstep is compared with), e.g.
`--set mavlink.gcs_link=false` to fly without the vehicles' GCS links.

This VM's neighbours move every figure by 10-20 % from one run to the next, in stretches. `--repeat K` flies
each size K times and prints the median and range; `--vs DIR` alternates every run with the same run of
another checkout of Swarmlink (e.g. `git worktree add /tmp/base HEAD~3`), so both see the same stretches, and
prints the ratio of the medians and in how many pairs this tree's CPU per agent was the lower. Before and after
the flights it times a fixed reference workload (`bench/reference.py`) and prints the CPU figures scaled to the
machine of docs/benchmarks.md, so that runs on other machines compare.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from procs import cpu_by_role, pids_of  # bench/procs.py
from reference import HOME_MS, reference_ms, scaled  # bench/reference.py

from gcs.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
PROFILE_S = 6.0


def scenario(n: int, folder: Path) -> Path:
    path = folder / f"ring{n}.yaml"
    if path.exists():  # the same size flown again (--repeat, --vs): the same file
        return path
    pins = ",".join(str(i) for i in range(1, n + 1, 4))
    subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", str(n), "--topology",
                    "bidirectional-ring", "--pins", pins, "-o", str(path)], check=True, cwd=ROOT,
                   stdout=subprocess.DEVNULL)
    return path


# The stages of a tick, by the frame that runs each (function, file; no function: any in the file): a sample holding
# the GIL belongs to the first stage here whose frame is on its stack, so a stage that runs inside another comes
# first (an agent alone reads its MAVLink input inside the tick's preparation). Zenoh's callbacks run on their own
# threads.
STAGES: tuple[tuple[str, str, str], ...] = (  # (stage, py-spy's qualified function name, file)
    ("input (MAVLink in, the vehicle's state)", "HostIntake.drain", "gcs/agent/intake.py"),
    ("input (MAVLink in, the vehicle's state)", "Agent.serve", "gcs/agent/loop.py"),  # an agent alone
    ("prediction and the law's inputs", "Agent.prepare", "gcs/agent/loop.py"),
    ("the law, all agents at once", "solve_many", "gcs/agent/batch.py"),
    ("setpoints out", "Agent.steer", "gcs/agent/loop.py"),
    ("setpoints out", "SetpointOutbox.send", "gcs/agent/outbox.py"),
    ("estimates out, status", "Agent.publish", "gcs/agent/loop.py"),
    ("records and status lines", "DeferredWork.run", "gcs/agent/deferred.py"),
    ("tick bookkeeping (period, landing asked)", "Agent.begin", "gcs/agent/loop.py"),
    ("Zenoh callbacks (estimates in)", "", "gcs/bus/"),
    ("vehicle physics", "", "simvehicle/physics.py"),
    ("vehicle: telemetry out", "SimVehicle.send_fixed_rate", "simvehicle/vehicle.py"),
    ("vehicle: telemetry out", "TelemetryBatch.send", "simvehicle/telemetry_batch.py"),
    ("vehicle: MAVLink in", "MavlinkServer.poll", "simvehicle/server.py"),
    ("vehicle: telemetry out", "MavlinkServer.send_due", "simvehicle/server.py"),
    ("vehicle: modes and commands", "SimVehicle.serve", "simvehicle/vehicle.py"),
)


def stage_of(frames: list[str]) -> str:
    """The stage of one sampled stack (frames `function (file:line)`, outermost first)."""
    for name, function, path in STAGES:
        for f in frames:
            fn, _, where = f.partition(" (")
            if (not function or fn == function) and path in where:
                return name
    return "other"


def profile(pid: int, seconds: float, out: Path) -> list[str]:
    """py-spy's top functions of one process (own time, and cumulative for this project's code), or why not."""
    if shutil.which("py-spy") is None:
        return ["(py-spy not installed: pip install py-spy)"]
    raw = out.with_suffix(".txt")
    # --gil: only samples that hold the GIL (idle waits in select, sleeps and Zenoh's threads are not work)
    res = subprocess.run(["py-spy", "record", "--pid", str(pid), "--duration", str(int(seconds)), "--format", "raw",
                          "--output", str(raw), "--nonblocking", "--gil"], capture_output=True, text=True)
    if res.returncode != 0 or not raw.exists():
        return [f"(py-spy failed: {res.stderr.strip()[-200:]})"]
    own: dict[str, int] = {}
    cum: dict[str, int] = {}
    stages: dict[str, int] = {}
    total = 0
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not count.isdigit():
            continue
        frames = stack.split(";")
        own[frames[-1]] = own.get(frames[-1], 0) + int(count)
        stage = stage_of(frames)
        stages[stage] = stages.get(stage, 0) + int(count)
        for f in {f.split(" (")[0] for f in frames if "(gcs/" in f or "(simvehicle/" in f}:
            cum[f] = cum.get(f, 0) + int(count)
        total += int(count)
    pct = lambda c: f"{100.0 * c / max(1, total):5.1f} %"  # noqa: E731
    lines = [f"{total} samples holding the GIL; by stage of the tick:"]
    lines += [f"  {pct(c)}  {name}" for name, c in sorted(stages.items(), key=lambda kv: -kv[1])]
    lines += ["own time:"]
    lines += [f"  {pct(c)}  {name[:110]}" for name, c in sorted(own.items(), key=lambda kv: -kv[1])[:10]]
    lines += ["cumulative (this project's functions):"]
    lines += [f"  {pct(c)}  {name[:110]}" for name, c in sorted(cum.items(), key=lambda kv: -kv[1])[2:14]]
    return lines


def engaged(run_dir: Path) -> bool:
    """Agent 1 has engaged formation control (its log: agent-1.log, or its host's agents-1-K.log)."""
    for log in (run_dir / "logs").glob("agent*-1*.log"):
        text = log.read_text(errors="replace")
        if "formation control engaged" in text and (log.name == "agent-1.log" or "agent 1: OFFBOARD" in text):
            return True
    return False


def sets(overrides: tuple[str, ...]) -> list[str]:
    return [x for o in overrides for x in ("--set", o)]


def one_run(n: int, duration: float, folder: Path, lockstep: bool, want_profile: bool, per_process: int,
            tree: Path = ROOT, overrides: tuple[str, ...] = ()) -> dict:
    """One `gcs up` of the ring of n, by the checkout in `tree` (this one by default)."""
    cfg = scenario(n, folder)
    run_dir = folder / f"run{n}{'-lockstep' if lockstep else ''}"
    shutil.rmtree(run_dir, ignore_errors=True)  # a repeat writes afresh
    window = max(1.0, min(duration, 10.0) - 3.0)
    flight = duration + (PROFILE_S + 2.0 if want_profile else 0.0)  # the profile comes after the CPU window
    argv = [sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(flight), "--run-dir", str(run_dir),
            "--set", f"sim.agents_per_process={min(n, per_process)}", *sets(overrides)]
    if lockstep:
        argv.append("--lockstep")
    elif (tree / "gcs" / "sim" / "cost_model.py").exists():
        argv.append("--force")  # measure what the cost model would refuse, too
    t_start = time.monotonic()
    env = {**os.environ, "PYTHONPATH": str(tree)}  # `python -m gcs` of that tree, not the installed one
    p = subprocess.Popen(argv, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while p.poll() is None and not ((run_dir / "logs").exists() and engaged(run_dir)):
        time.sleep(0.2)
    time.sleep(2.0)
    cpu_a, t_a = cpu_by_role(p.pid), time.monotonic()
    time.sleep(window)
    cpu_b, t_b = cpu_by_role(p.pid), time.monotonic()
    prof: dict[str, list[str]] = {}
    if want_profile and p.poll() is None:
        agents, hosts = pids_of(p.pid, " agent "), pids_of(p.pid, "simvehicle")
        if agents:
            prof["agent process"] = profile(agents[0], PROFILE_S, folder / f"prof-agent-{n}")
        if hosts and p.poll() is None:
            prof["vehicle host"] = profile(hosts[0], PROFILE_S / 2, folder / f"prof-vehicle-{n}")
    p.wait()
    wall = time.monotonic() - t_start
    summary = json.loads((run_dir / "summary.json").read_text()) if (run_dir / "summary.json").exists() else {}
    span = t_b - t_a
    summary["cpu_per_vehicle"] = 100.0 * (cpu_b.get("vehicle", 0) - cpu_a.get("vehicle", 0)) / span / n
    summary["cpu_per_agent"] = 100.0 * (cpu_b.get("agent", 0) - cpu_a.get("agent", 0)) / span / n
    summary["wall_s"] = wall
    summary["profile"] = prof
    return summary


def gap_to_sim(n: int, duration: float, folder: Path, summary: dict, overrides: tuple[str, ...] = ()) -> str:
    """`gcs sim` of the same scenario and duration, against a lockstep run: the steady max, agent by agent."""
    sim_dir = folder / f"sim{n}"
    res = subprocess.run([sys.executable, "-m", "gcs", "sim", str(folder / f"ring{n}.yaml"), "--duration",
                          str(duration), "--run-dir", str(sim_dir), *sets(overrides)], cwd=ROOT, capture_output=True,
                         text=True)
    if res.returncode != 0 or not (sim_dir / "summary.json").exists():
        return f"gcs sim failed (exit {res.returncode}): {res.stderr.strip()[-200:]}"
    sim = {a["id"]: a for a in json.loads((sim_dir / "summary.json").read_text())["agents"]}
    pairs = [(a["steady_max_m"], sim[a["id"]]["steady_max_m"]) for a in summary.get("agents", [])
             if a.get("steady_max_m") is not None and sim.get(a["id"], {}).get("steady_max_m") is not None]
    if not pairs:
        return "no steady figures to compare"
    lock, ref = zip(*pairs)
    gap = max(abs(x - y) for x, y in pairs)
    return (f"lockstep vs gcs sim, steady max agent by agent: at most {100 * gap:.3f} cm apart (lockstep "
            f"{100 * min(lock):.1f}-{100 * max(lock):.1f} cm, gcs sim {100 * min(ref):.1f}-{100 * max(ref):.1f} cm)")


TARGET_N = 32  # issue 11's targets for a real-time run of 32 agents
TARGETS = (("loop_hz", min, ">=", 99.5, "Hz"), ("loop_period_p99_ms", max, "<=", 15.0, "ms"),
           ("steady_max_m", max, "<=", 0.05, "m"))


def targets(s: dict) -> str:
    """Issue 11's targets for 32 agents in real time, each with the worst agent's figure: met or missed."""
    said = []
    for key, agg, op, bound, unit in TARGETS:
        x = worst(s, key, agg)
        ok = x >= bound if op == ">=" else x <= bound
        said.append(f"{key} {x:.4g} {op} {bound:g} {unit}: {'met' if ok else 'MISSED'}")
    return "; ".join(said)


def worst(s: dict, key: str, agg=max) -> float:
    vals = [a.get(key) for a in s.get("agents", [])]
    return agg(float("inf") if v is None else float(v) for v in vals) if vals else float("nan")


def cpu(s: dict) -> float:
    """CPU per agent, the vehicle share included (% of one core)."""
    return s["cpu_per_vehicle"] + s["cpu_per_agent"]


def row(n: int, s: dict, mode: str, label: str = "") -> str:
    passed = bool(s.get("passed"))
    clock = s.get("clock", {}).get("kind", "real time")
    rtf = s.get("clock", {}).get("real_time_factor")
    return (f"{label}{n:4d} {mode:9s} {s['cpu_per_vehicle']:6.2f} {s['cpu_per_agent']:6.2f} "
            f"{cpu(s):6.2f} {worst(s, 'loop_hz', min):7.1f} "
            f"{worst(s, 'skipped_ticks'):5.0f} {worst(s, 'loop_period_p99_ms'):7.2f} "
            f"{worst(s, 'state_age_p99_ms'):7.2f} "
            f"{worst(s, 'settle_time_0p1_s'):7.2f} {100 * worst(s, 'steady_max_m'):8.1f} "
            f"{'' if rtf is None else f'{rtf:5.2f}':>5s} {clock:10s} {'yes' if passed else 'no'}")


CPU_TARGET_N, CPU_TARGET = 16, 5.0  # issue 11: CPU per agent, vehicle share included, at N = 16


REF_MS = [0.0]  # this run's reference workload (bench/reference.py), measured before the flights


def spread(n: int, runs: list[dict]) -> str:
    """The median and range of K runs of one size, and how many met the targets."""
    c = [cpu(s) for s in runs]
    said = [f"CPU per agent median {statistics.median(c):.2f} % ({min(c):.2f}-{max(c):.2f}; "
            f"{scaled(statistics.median(c), REF_MS[0]):.2f} % scaled to the reference machine), vehicle share "
            f"{statistics.median(s['cpu_per_vehicle'] for s in runs):.2f}, agent {statistics.median(s['cpu_per_agent'] for s in runs):.2f}",
            f"passed {sum(bool(s.get('passed')) for s in runs)} of {len(runs)}"]
    if n == CPU_TARGET_N:
        said.append(f"<= {CPU_TARGET:g} % in {sum(x <= CPU_TARGET for x in c)} of {len(runs)}")
    if n == TARGET_N:
        said.append(f"issue 11's targets all met in {sum('MISSED' not in targets(s) for s in runs)} of {len(runs)}")
    return "; ".join(said)


def side_by_side(mine: list[dict], theirs: list[dict]) -> str:
    a, b = [cpu(s) for s in mine], [cpu(s) for s in theirs]
    lower = sum(x < y for x, y in zip(a, b))
    return (f"this tree / --vs: CPU per agent {statistics.median(a) / statistics.median(b):.3f} (medians "
            f"{statistics.median(a):.2f} and {statistics.median(b):.2f} %), lower in {lower} of {len(a)} pairs")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="4,8,16,32,64")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--lockstep", action="store_true", help="also fly each size in lockstep")
    ap.add_argument("--profile", action="store_true", help="py-spy one agent and one vehicle host per size")
    ap.add_argument("--agents-per-process", type=int, default=32,
                    help="sim.agents_per_process (1: one process per agent, the default of gcs up)")
    ap.add_argument("--repeat", type=int, default=1, help="fly each size this many times (real time)")
    ap.add_argument("--vs", type=Path, help="another checkout of Swarmlink, flown alternately with this one")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario override for every flight (repeatable), as gcs up --set takes it")
    args = ap.parse_args()
    sizes = [int(x) for x in args.sizes.split(",")]
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.vs is not None and not (args.vs / "gcs" / "__main__.py").is_file():
        ap.error(f"--vs {args.vs}: not a checkout of Swarmlink (no gcs/__main__.py there)")
    if args.set:  # a bad override is said now, with its key, not as a row of failed flights
        with tempfile.TemporaryDirectory() as tmp:
            try:
                load_scenario(scenario(sizes[0], Path(tmp)), args.set)
            except ScenarioError as exc:
                ap.error(f"--set: {exc}")
    sides = [("this ", ROOT)] + ([("vs   ", args.vs.resolve())] if args.vs is not None else [])
    REF_MS[0] = reference_ms()
    print(f"this machine's speed: the reference workload (bench/reference.py) took {REF_MS[0]:.0f} ms of CPU "
          f"({HOME_MS:.0f} ms on the machine of docs/benchmarks.md): CPU figures scale by {HOME_MS / REF_MS[0]:.2f}")
    print(f"bidirectional ring, every 4th agent pinned, gcs up for {args.duration:g} s per run, "
          f"{os.cpu_count()} cores (load average {os.getloadavg()[0]:.2f}); vehicles per process: the launcher's "
          f"choice, agents per process: up to {args.agents_per_process}; CPU in % of one core"
          + (f"; overrides: {' '.join(args.set)}" if args.set else ""))
    if args.vs is not None:
        print(f"this tree: {ROOT}; --vs: {args.vs.resolve()} (alternating, this tree first)")
    pad = " " * 5 if args.vs is not None else ""
    print(pad + "   N mode      veh/N  agt/N  sum/N  loop_hz  skip  p99_ms  age_ms settle_s steady_cm  rtf  clock"
          "      passed")
    results: dict[str, dict[int, list[dict]]] = {"real time": {}, "lockstep": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            for mode in ("real time", "lockstep") if args.lockstep else ("real time",):
                by_side: dict[str, list[dict]] = {label: [] for label, _ in sides}
                for k in range(args.repeat if mode == "real time" else 1):
                    for label, tree in sides:
                        s = one_run(n, args.duration, Path(tmp), mode == "lockstep",
                                    args.profile and mode == "real time" and k == 0, args.agents_per_process, tree,
                                    tuple(args.set))
                        by_side[label].append(s)
                        print(row(n, s, mode, label if args.vs is not None else ""), flush=True)
                        if mode == "real time" and n == TARGET_N:
                            print(pad + "     issue 11's targets: " + targets(s), flush=True)
                        if mode == "lockstep":
                            print(pad + "     " + gap_to_sim(n, args.duration, Path(tmp), s, tuple(args.set)), flush=True)
                        for who, lines in s["profile"].items():
                            print(f"{pad}     py-spy, one {who} at N = {n} (own time):")
                            for line in lines:
                                print(pad + "       " + line)
                if mode == "real time" and (args.repeat > 1 or args.vs is not None):
                    for label, runs in by_side.items():
                        print(f"{pad}     {label.strip() if args.vs is not None else ''} N = {n}, {len(runs)} "
                              f"run(s): " + spread(n, runs), flush=True)
                    if args.vs is not None:
                        print(f"{pad}     " + side_by_side(*by_side.values()), flush=True)
                results[mode][n] = by_side[sides[0][0]]
    for mode, by_n in results.items():
        ok = [n for n, runs in by_n.items() if all(s.get("passed") for s in runs)]
        if by_n:
            print(f"largest N passing in {mode}{' in every run' if args.repeat > 1 else ''}"
                  f"{' (this tree)' if args.vs is not None else ''}: {max(ok) if ok else 'none'}")
    after = reference_ms()
    print(f"the reference workload after the flights: {after:.0f} ms ({100 * (after / REF_MS[0] - 1):+.0f} % over "
          "the run: the machine's own drift)")


if __name__ == "__main__":
    main()
