"""Swarms beyond the paper's four: a generated 16-agent ring flown by hosted vehicles and agents, and lockstep
(every process on one simulated clock): deterministic, and in agreement with `gcs sim`."""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from .conftest import ROOT, processes_mentioning, scenario_copy

pytestmark = pytest.mark.integration


def _generated(tmp_path, n: int):
    """`gcs scenario new` (bidirectional ring, every 4th agent pinned), with ports of its own."""
    src = tmp_path / f"ring{n}.yaml"
    pins = ",".join(str(i) for i in range(1, n + 1, 4))
    subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", str(n), "--topology",
                    "bidirectional-ring", "--pins", pins, "-o", str(src)], cwd=ROOT, check=True, capture_output=True)
    return scenario_copy(tmp_path, str(src))


def _up(launch, cfg, run_dir, *args: str, timeout: float = 240):
    p = launch("up", str(cfg), "--run-dir", str(run_dir), *args, marker=str(cfg))
    out, err = p.communicate(timeout=timeout)
    summary = run_dir / "summary.json"
    assert summary.exists(), (f"gcs up exited {p.returncode} without {summary}", out[-3000:], err[-3000:])
    return p.returncode, out, err, json.loads(summary.read_text())


def _sim_agents(tmp_path, cfg, duration_s: float) -> dict[int, dict]:
    """`gcs sim` of the same scenario: its per-agent summary by id."""
    sim_dir = tmp_path / "sim"
    subprocess.run([sys.executable, "-m", "gcs", "sim", str(cfg), "--duration", str(duration_s), "--run-dir",
                    str(sim_dir)], cwd=ROOT, check=True, capture_output=True, timeout=120)
    return {s["id"]: s for s in json.loads((sim_dir / "summary.json").read_text())["agents"]}


def test_sixteen_agents_fly_from_hosted_processes_and_agree_with_gcs_sim(tmp_path, launch):
    """16 agents, two processes of 8, the vehicles in one host. In lockstep: the real-time figures are the
    benchmark's (bench/bench_scale.py); a test must not depend on what else shares the 2 cores."""
    cfg = _generated(tmp_path, 16)
    run_dir = tmp_path / "run"
    code, out, err, summary = _up(launch, cfg, run_dir, "--duration", "10", "--lockstep",
                                  "--set", "sim.agents_per_process=8")
    assert code == 0 and summary["passed"], (out[-3000:], err[-2000:])
    assert summary["clock"]["kind"] == "lockstep"
    logs = sorted(p.name for p in (run_dir / "logs").iterdir())
    assert logs == ["agents-1-8.log", "agents-9-16.log", "leader.log", "router.log", "vehicles-1-16.log"]
    for a in summary["agents"]:
        assert a["final_phase"] == "done" and a["steady_max_m"] <= 0.1 and a["loop_hz"] > 99.0
    # every hosted agent kept its own link: its own tlog
    assert all((run_dir / f"agent_{i}.tlog").stat().st_size > 10_000 for i in range(1, 17))
    sim = _sim_agents(tmp_path, cfg, 10)
    for a in summary["agents"]:
        assert abs(a["steady_max_m"] - sim[a["id"]]["steady_max_m"]) < 0.02, (a, sim[a["id"]])
    assert processes_mentioning(str(cfg)) == []


def test_sixteen_agents_fly_in_real_time_from_one_agent_host(tmp_path, launch):
    """The issue's real-time 16: one process of 16 agents, one of 16 vehicles, on the wall clock, passing the
    generated scenario's own criteria (bench/bench_scale.py measures the figures: ~4.5 % of a core an agent)."""
    cfg = _generated(tmp_path, 16)
    run_dir = tmp_path / "run"
    code, out, err, summary = _up(launch, cfg, run_dir, "--duration", "10", "--set", "sim.agents_per_process=16")
    assert code == 0 and summary["passed"], (out[-3000:], err[-2000:])
    assert summary["clock"]["kind"] == "real time"
    logs = sorted(p.name for p in (run_dir / "logs").iterdir())
    assert logs == ["agents-1-16.log", "leader.log", "vehicles-1-16.log"]  # no router: lockstep only
    assert all(a["final_phase"] == "done" for a in summary["agents"])
    assert processes_mentioning(str(cfg)) == []


def _rows(run_dir, aid: int, epoch: float) -> list[tuple]:
    """An agent's records with times relative to the run's simulated epoch (everything else verbatim)."""
    with (run_dir / f"agent_{aid}.csv").open() as fh:
        return [tuple(f"{float(v) - epoch:.4f}" if k in ("t_wall", "t_state") else v for k, v in row.items())
                for row in csv.DictReader(fh)]


def _epoch(run_dir) -> float:
    meta = json.loads((run_dir / "meta.json").read_text())
    return float(next(o.split("=", 1)[1] for o in meta["overrides"] if o.startswith("sim.epoch_s=")))


def test_lockstep_runs_repeat_exactly_and_agree_with_gcs_sim(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    runs = []
    for k in range(2):
        run_dir = tmp_path / f"lockstep{k}"
        code, out, err, summary = _up(launch, cfg, run_dir, "--duration", "6", "--lockstep")
        assert code == 0 and summary["passed"], (out[-3000:], err[-2000:])
        assert summary["clock"]["kind"] == "lockstep" and summary["clock"]["real_time_factor"] > 0
        runs.append((run_dir, summary))
    (a_dir, a), (b_dir, b) = runs
    for i in (1, 2, 3, 4):  # the same records to the last digit, whatever the machine was doing
        assert _rows(a_dir, i, _epoch(a_dir)) == _rows(b_dir, i, _epoch(b_dir))
    sim = _sim_agents(tmp_path, cfg, 6)
    for ag in a["agents"]:
        assert abs(ag["steady_max_m"] - sim[ag["id"]]["steady_max_m"]) < 0.02, (ag, sim[ag["id"]])
    assert yaml.safe_load((a_dir / "scenario.yaml").read_text())["name"]
    assert processes_mentioning(str(cfg)) == []


def test_lockstep_refuses_emulated_links_naming_the_key(tmp_path):
    cfg = scenario_copy(tmp_path)
    r = subprocess.run([sys.executable, "-m", "gcs", "up", str(cfg), "--lockstep", "--delay-ms", "30"], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "links:" in r.stderr and "--lockstep" in r.stderr and "Traceback" not in r.stderr


def test_a_lockstep_member_killed_in_flight_ends_the_run_instead_of_stopping_the_clock(tmp_path, launch):
    """The clock waits for every member: one that dies without leaving (SIGKILL) is left for it by the launcher,
    so the run ends with the death said, instead of hanging until Ctrl-C."""
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--run-dir", str(run_dir), "--duration", "30", "--lockstep", marker=str(cfg))
    log = run_dir / "logs" / "agents-1-4.log"
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and "formation control engaged" not in (log.read_text() if log.exists() else ""):
        time.sleep(0.2)
    host = [pid for pid in processes_mentioning(str(cfg))
            if b"gcs\0agent" in Path(f"/proc/{pid}/cmdline").read_bytes()]
    assert len(host) == 1, host
    os.kill(host[0], signal.SIGKILL)
    out, err = p.communicate(timeout=90)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 1 and not summary["passed"]
    assert "agents-1-4 killed by SIGKILL" in out + err, (out[-2000:], err[-2000:])
    assert processes_mentioning(str(cfg)) == []
