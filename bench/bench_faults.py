"""The start and the faults of issues 25 and 29, on real `gcs up` square4 flights: (a) vehicles Swarmlink did not
start (`sim.vehicles: external`, one simvehicle process each, as PX4 SITL instances), (b) agent 3 killed 8 s
into the flight and restarted (supervision.restart: on-failure), (c) the same with restart: never (the graph
repaired around it), (d) agent 1 frozen (SIGSTOP) for 2 s 8 s into the flight. Each case flown `--repeat` times;
prints per case the median (and range) of the settle time, the steady max error, the kill-to-re-engage time, the live
agents' worst error after the kill, and for the freeze the time from SIGCONT to the agent's "re-engaged" and until
it is back within 0.1 m of its slot; asserts nothing.

    python bench/bench_faults.py [--repeat 2] [--cases external,restart,repin,freeze]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.control.formation import formation_error  # noqa: E402
from gcs.scenario.records import read_table  # noqa: E402
from gcs.scenario.loader import load_scenario  # noqa: E402

FLIGHT_S, KILL_AT_S = 18.0, 8.0
FREEZE_S = 2.0


def _log_stamp(line: str) -> float:
    """The wall time of a log line (`YYYY-mm-dd HH:MM:SS,mmm ...`)."""
    return time.mktime(time.strptime(line[:19], "%Y-%m-%d %H:%M:%S")) + int(line[20:23]) / 1e3


def _scenario(tmp: Path, case: str, k: int) -> Path:
    raw = yaml.safe_load((ROOT / "configs" / "square4.yaml").read_text())
    raw["instance"] = 7 + k  # ports of its own
    raw["swarm_id"] = f"bench{os.getpid()}{case}{k}"
    if case == "external":
        raw["sim"] = {"vehicles": "external"}
    if case == "repin":
        raw["supervision"] = {"restart": "never"}
    path = tmp / f"{case}{k}.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def _fly(cfg: Path, run: Path, case: str) -> dict:
    vehicles = []
    if case == "external":
        vehicles = [subprocess.Popen([sys.executable, "-m", "simvehicle", str(cfg), "--id", str(i)], cwd=ROOT,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
                    for i in (1, 2, 3, 4)]
    out = run.parent / f"{run.name}.txt"
    with open(out, "w") as f:
        p = subprocess.Popen([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(FLIGHT_S), "--run-dir",
                              str(run)], cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
    killed = resumed = None
    try:
        if case == "freeze":
            while "synchronised start" not in out.read_text():
                time.sleep(0.05)
            time.sleep(KILL_AT_S)
            pids = subprocess.run(["pgrep", "-f", f"gcs agent --config {cfg} --id 1 "], capture_output=True,
                                  text=True).stdout.split()
            for pid in pids:
                os.kill(int(pid), signal.SIGSTOP)
            time.sleep(FREEZE_S)
            for pid in pids:
                os.kill(int(pid), signal.SIGCONT)
            resumed = time.time()
        if case in ("restart", "repin"):
            while "synchronised start" not in out.read_text():
                time.sleep(0.05)
            time.sleep(KILL_AT_S)
            pids = subprocess.run(["pgrep", "-f", f"gcs agent --config {cfg} --id 3 "], capture_output=True, text=True).stdout
            for pid in pids.split():
                os.kill(int(pid), signal.SIGKILL)
            killed = time.time()
        p.wait(180)
    finally:
        for v in vehicles:
            os.killpg(v.pid, signal.SIGINT)
            v.wait(10)
    summary = json.loads((run / "summary.json").read_text())
    row = {"code": p.returncode,
           "settle_s": max(a["settle_time_0p1_s"] or float("nan") for a in summary["agents"] if a["id"] != 3),
           "steady_max_m": max(a["steady_max_m"] or float("nan") for a in summary["agents"] if a["id"] != 3)}
    if resumed is not None:
        lines = (run / "logs" / "agent-1.log").read_text().splitlines()
        again = [_log_stamp(line) for line in lines if "re-engaged" in line]
        if again:
            row["reengaged_after_resume_s"] = again[-1] - resumed
        sc, t0 = load_scenario(cfg), summary["t0_wall"]
        table = read_table(run / "agent_1.csv")
        after = (table.t_state >= resumed) & (table.t_state - t0 <= FLIGHT_S)
        p0 = np.array([sc.leader.trajectory.sample(float(t - t0))[0] for t in table.t_state[after]])
        err = formation_error(table.p[after], np.array(sc.agent(1).offset_m), p0)
        out_idx = np.nonzero(err > 0.1)[0]
        row["within_0p1_after_resume_s"] = (float(table.t_state[after][out_idx[-1]] - resumed) if out_idx.size
                                            else 0.0)
    if killed is not None:
        sc, t0 = load_scenario(cfg), summary["t0_wall"]
        worst = 0.0
        for i in (1, 2, 4):
            table = read_table(run / f"agent_{i}.csv")
            after = (table.t_state >= killed) & (table.t_state - t0 <= FLIGHT_S)
            p0 = np.array([sc.leader.trajectory.sample(float(t - t0))[0] for t in table.t_state[after]])
            err = formation_error(table.p[after], np.array(sc.agent(i).offset_m), p0)
            worst = max(worst, float(err.max()) if err.size else 0.0)
        row["live_worst_after_kill_m"] = worst
        log = (run / "logs" / "agent-3.log").read_text().splitlines()
        engaged = [line for line in log if "formation control engaged" in line]
        if len(engaged) >= 2:
            row["reengaged_after_kill_s"] = _log_stamp(engaged[-1]) - killed
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--cases", default="external,restart,repin")
    args = ap.parse_args()
    print(f"machine: {os.cpu_count()} cores; square4, {FLIGHT_S:g} s flights, agent 3 killed {KILL_AT_S:g} s in")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for case in args.cases.split(","):
            rows = [_fly(_scenario(tmp, case, k), tmp / f"{case}-{k}", case) for k in range(args.repeat)]
            print(f"{case}: exit codes {[r['code'] for r in rows]}")
            for key in sorted({k for r in rows for k in r} - {"code"}):
                vals = [r[key] for r in rows if key in r]
                print(f"  {key:26s} median {statistics.median(vals):7.3f}  range {min(vals):.3f}..{max(vals):.3f}")


if __name__ == "__main__":
    main()
