"""Runtime topology and membership on a flying swarm (real processes, UDP and Zenoh on 127.0.0.1)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gcs.control.formation import formation_error
from gcs.scenario.records import read_table
from gcs.scenario import load_scenario

from .conftest import ROOT, processes_mentioning, scenario_copy, wait_for

pytestmark = pytest.mark.integration


def _gcs(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gcs", *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


def _lines(path) -> str:
    try:
        return path.read_text()
    except OSError:
        return ""


def _errors(scenario, csv_path, t0):
    d = read_table(csv_path)
    t = d.t_state[d.engaged] - t0
    p0 = np.array([scenario.leader.trajectory.sample(x)[0] for x in t])
    f = np.array(scenario.agent(int(csv_path.stem.split("_")[1])).offset_m)
    return t, formation_error(d.p[d.engaged], f, p0), formation_error(d.p_hat[d.engaged], f, p0)


def test_leader_link_moves_from_1_to_3_in_flight(tmp_path, launch):
    cfg = scenario_copy(tmp_path, mutate=lambda r: r.update(topology_schedule=[{"at_s": 6.0, "leader": [3]}]))
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "13", "--run-dir", str(run_dir), marker=str(cfg))
    out, err = p.communicate(timeout=120)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 0, (out[-2000:], err[-2000:])
    change = summary["topology"]["changes"][-1]
    assert change["version"] == 2 and set(change["apply_latency_ms"]) == {"1", "2", "3", "4"}
    sc = load_scenario(cfg)
    for i in range(1, 5):
        t, form, obs = _errors(sc, run_dir / f"agent_{i}.csv", summary["t0_wall"])
        after = t > 3.0  # settled before the move at 6 s; no spike above 0.1 m through and after it
        assert form[after].max() < 0.1, (i, form[after].max())
        assert obs[t > 11.0].max() < 0.05  # the observer re-converged on the new root
    assert "hears: 3 (w=1), leader" not in out  # the table is not a graph dump
    log1 = _lines(run_dir / "logs" / "agent-3.log")
    assert "applied topology v2: hears [4] and the leader" in log1


def test_isolating_cut_is_refused_unless_forced_and_then_reported(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    # four `gcs topology` commands while it flies: a second or more each on a slow machine
    p = launch("up", str(cfg), "--duration", "14", "--run-dir", str(run_dir), marker=str(cfg))
    assert wait_for(lambda: "synchronised start" in _lines(run_dir / "logs" / "agent-1.log")
                    or "formation control engaged" in _lines(run_dir / "logs" / "agent-1.log"), 30)
    refused = _gcs("topology", "cut", "4", "1", "--config", str(cfg))
    assert refused.returncode == 2 and "agents [2, 3, 4] cannot be reached" in refused.stdout
    bad_id = _gcs("topology", "link", "9", "1", "--config", str(cfg))
    assert bad_id.returncode == 2 and "unknown agent id 9" in bad_id.stdout
    forced = _gcs("topology", "cut", "4", "1", "--config", str(cfg), "--force")
    assert forced.returncode == 0, forced.stdout + forced.stderr
    assert "WARNING" in forced.stdout and "published topology v2" in forced.stdout
    show = _gcs("topology", "show", "--config", str(cfg))
    assert "FORCED" in show.stdout and "WARNING: agents [2, 3, 4] cannot reach the leader" in show.stdout
    out, _ = p.communicate(timeout=60)
    assert "WARNING: topology v2 was forced" in out  # on the live status lines


def test_killed_agent_is_detected_its_vehicle_holds_and_a_restart_rejoins(tmp_path, launch):
    def mutate(raw: dict) -> None:  # the rejoin by hand (gcs up restarts a dead agent itself by default)
        raw["control"]["land_timeout_s"] = 8.0
        raw["supervision"] = {"restart": "never"}

    cfg = scenario_copy(tmp_path, mutate=mutate)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "40", "--run-dir", str(run_dir), marker=str(cfg))
    logs = run_dir / "logs"
    assert wait_for(lambda: "formation control engaged" in _lines(logs / "agent-2.log"), 30)
    time.sleep(3.0)  # settled
    (pid,) = [q for q in processes_mentioning(str(cfg)) if "--id 2 --run-dir" in _cmdline(q) and " agent " in _cmdline(q)]
    os.kill(pid, signal.SIGKILL)
    killed = time.time()
    # agent 1 hears agent 2: it drops it from its sums within 1 s (liveliness)
    # (by its liveliness, or by the topology repaired around it: supervision.on_loss repin)
    assert wait_for(lambda: any(w in _lines(logs / "agent-1.log") for w in ("neighbour 2 lost", "applied topology v2")), 3)
    # the vehicle fails over on its own (offboard loss -> HOLD) and stays armed in the air
    assert wait_for(lambda: "HOLD" in _lines(logs / "vehicle-2.log") or "Offboard" in _lines(logs / "vehicle-2.log"), 5)
    show = _gcs("topology", "show", "--config", str(cfg))
    assert "agent 2: lost" in show.stdout
    rejoin_dir = tmp_path / "rejoin"
    agent = subprocess.Popen([sys.executable, "-m", "gcs", "agent", "--config", str(cfg), "--id", "2",
                              "--run-dir", str(rejoin_dir)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, start_new_session=True)
    try:
        assert wait_for(lambda: (rejoin_dir / "agent_2.csv").exists() and _engaged_rows(rejoin_dir / "agent_2.csv") > 600, 30)
    finally:
        agent.send_signal(signal.SIGTERM)
        out, _ = agent.communicate(timeout=30)
    assert "no disarm" not in out
    facts = json.loads((rejoin_dir / "agent_2.json").read_text())
    assert facts["t0_wall"] is not None
    t, form, _ = _errors(load_scenario(cfg), rejoin_dir / "agent_2.csv", facts["t0_wall"])
    assert form[-200:].max() < 0.1, form[-200:].max()  # re-converged
    d = read_table(rejoin_dir / "agent_2.csv")
    flying = np.isin(d.phase, ["prestream", "arming", "engaging", "flying"])
    assert np.all(d.armed[flying])  # taken over in the air, never disarmed
    assert np.all(d.p[flying, 2] > 1.0)
    assert killed < facts["engaged_wall"]
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)


def _cmdline(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _engaged_rows(path) -> int:
    try:
        return int(read_table(path).engaged.sum())
    except (OSError, KeyError, IndexError, ValueError):
        return 0
