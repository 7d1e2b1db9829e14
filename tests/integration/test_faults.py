"""Faults injected into a real `gcs up` square4 flight, 6 s after the synchronised start: a killed agent (restarted,
or left dead with the graph repaired around it and its vehicle landed by the launcher), a killed leader, an agent
frozen for 2 s, a run directory that fills up, and a killed launcher."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.control.formation import formation_error
from gcs.scenario.records import read_table
from gcs.scenario.loader import load_scenario

from .conftest import ROOT, processes_mentioning, scenario_copy, wait_for

pytestmark = pytest.mark.integration

FAULT_AT_S = 6.0  # the formation has settled (within 2-3 s of the start)
FLIGHT_S = 13.0  # 7 s after the fault: 5 s to be back within 0.1 m, and margin


def _start(cfg: Path, run: Path, *args: str, out: Path | None = None) -> tuple[subprocess.Popen, Path]:
    out = out or run.parent / f"{run.name}.txt"  # the live table and the log, never on the disk under test
    with open(out, "w") as f:
        p = subprocess.Popen([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(FLIGHT_S), "--run-dir",
                              str(run), *args], cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True)
    return p, out


def _after_start(out: Path, seconds: float) -> float:
    assert wait_for(lambda: "synchronised start" in out.read_text(), 60), out.read_text()[-3000:]
    time.sleep(seconds)
    return time.time()


def _kill_agent(cfg: Path, agent: int) -> None:
    pids = [p for p in processes_mentioning(str(cfg)) if f"--id {agent} " in _cmdline(p) + " "
            and " agent " in _cmdline(p)]
    assert pids, "agent process not found"
    for pid in pids:
        os.kill(pid, signal.SIGKILL)


def _pids_of(cfg: Path, words: str) -> list[int]:
    return [p for p in processes_mentioning(str(cfg)) if words in _cmdline(p)]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _errors(cfg: Path, run: Path, agent: int, t0: float) -> tuple[np.ndarray, np.ndarray]:
    sc = load_scenario(cfg)
    table = read_table(run / f"agent_{agent}.csv")
    t = table.t_state - t0
    p0 = np.array([sc.leader.trajectory.sample(float(x))[0] for x in t])
    return t, formation_error(table.p, np.array(sc.agent(agent).offset_m), p0)


def _back_within(t: np.ndarray, err: np.ndarray, since: float, limit: float = 0.1) -> float:
    """Seconds after `since` from which the error stays below `limit` (to the end of the flight)."""
    window = (t >= since) & (t <= FLIGHT_S)
    late = t[window & (err > limit)]
    return float(late.max() - since) if late.size else 0.0


def test_a_killed_agent_is_restarted_rejoins_and_the_verdict_says_so(tmp_path):
    cfg, run = scenario_copy(tmp_path), tmp_path / "run"
    p, out = _start(cfg, run)
    try:
        _after_start(out, FAULT_AT_S)
        _kill_agent(cfg, 3)
        killed_wall = time.time()
        assert p.wait(120) == 1, out.read_text()[-4000:]
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    text = out.read_text()
    assert "agent-3 killed by SIGKILL after" in text and "restarting it (restart 1 of 3 within 60 s)" in text
    summary = json.loads((run / "summary.json").read_text())
    assert not summary["passed"] and "agent-3 killed by SIGKILL" in summary["stopped"]
    assert f"FAILED: {summary['stopped']}" in text
    t0 = summary["t0_wall"]
    for i in (1, 2, 4):  # the live agents are back within 0.1 m within 5 s of the kill (the graph repaired)
        t, err = _errors(cfg, run, i, t0)
        assert _back_within(t, err, killed_wall - t0) <= 5.0, f"agent {i}"
    t, err = _errors(cfg, run, 3, t0)
    assert t[0] < 1.0 and t[-1] > FLIGHT_S - 1.0  # its rows before the kill are kept, its second life appended
    log = (run / "logs" / "agent-3.log").read_text()
    assert log.count("formation control engaged") == 2  # it rejoined and flew again
    assert all(a["final_phase"] == "done" for a in summary["agents"]), summary["agents"]  # all landed, disarmed
    assert wait_for(lambda: processes_mentioning(str(cfg)) == [], 5)


def test_a_killed_leader_is_restarted_the_swarm_flies_on_and_the_verdict_says_so(tmp_path):
    cfg, run = scenario_copy(tmp_path), tmp_path / "run"
    p, out = _start(cfg, run)
    try:
        _after_start(out, FAULT_AT_S)
        [leader] = _pids_of(cfg, "-m gcs leader")
        os.kill(leader, signal.SIGKILL)
        killed_wall = time.time()
        assert p.wait(120) == 1, out.read_text()[-4000:]
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    text = out.read_text()
    assert "leader killed by SIGKILL after" in text and "restarting it (restart 1 of 3 within 60 s)" in text
    summary = json.loads((run / "summary.json").read_text())
    assert not summary["passed"] and "leader killed by SIGKILL" in summary["stopped"] and "PASSED" not in text
    t0 = summary["t0_wall"]
    t, err = _errors(cfg, run, 1, t0)  # the pinned agent hears the restarted leader: p0(t) of the same start
    assert _back_within(t, err, killed_wall - t0) <= 5.0
    assert all(a["final_phase"] == "done" for a in summary["agents"]), summary["agents"]


def test_a_frozen_agent_names_its_own_pause_and_re_engages(tmp_path):
    cfg, run = scenario_copy(tmp_path), tmp_path / "run"
    p, out = _start(cfg, run)
    try:
        _after_start(out, FAULT_AT_S)
        [agent] = [q for q in _pids_of(cfg, " agent ") if "--id 1 " in _cmdline(q) + " "]
        os.kill(agent, signal.SIGSTOP)
        time.sleep(2.0)
        os.kill(agent, signal.SIGCONT)
        resumed_wall = time.time()
        p.wait(120)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    log = (run / "logs" / "agent-1.log").read_text()
    assert "this agent's loop did not run for" in log  # its own pause, by its own clock, not "the machine is busy"
    assert "re-engaged" in log
    summary = json.loads((run / "summary.json").read_text())
    t, err = _errors(cfg, run, 1, summary["t0_wall"])
    assert _back_within(t, err, resumed_wall - summary["t0_wall"]) <= 5.0
    assert all(a["final_phase"] == "done" for a in summary["agents"]), summary["agents"]


def test_without_restarts_the_graph_is_repaired_around_the_dead_agent(tmp_path):
    cfg = scenario_copy(tmp_path, mutate=lambda raw: raw.update(supervision={"restart": "never"}))
    run = tmp_path / "run"
    p, out = _start(cfg, run)
    try:
        _after_start(out, FAULT_AT_S)
        _kill_agent(cfg, 3)
        killed_wall = time.time()
        assert p.wait(120) == 1, out.read_text()[-4000:]
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    text = out.read_text()
    assert "agent-3 killed by SIGKILL after" in text and "not restarted" in text
    assert "topology v2 cuts [2] from them and pins [1, 2, 3] to the leader" in text
    summary = json.loads((run / "summary.json").read_text())
    t0 = summary["t0_wall"]
    for i in (1, 2, 4):  # agent 2 heard only agent 3: pinned, it and the others hold the formation
        t, err = _errors(cfg, run, i, t0)
        assert _back_within(t, err, killed_wall - t0) <= 5.0, f"agent {i}"
    three = next(a for a in summary["agents"] if a["id"] == 3)
    assert "did not finish" in three.get("records_problem", ""), three  # judged on its rows, and said so
    # nobody flies vehicle 3 any more: the launcher landed it over its own link
    assert "landing vehicle 3, whose agent is lost" in text and "vehicle 3 (its agent lost) landed and disarmed" in text
    [landed] = summary["orphan_landings"]
    assert landed["agent"] == 3 and landed["landed"] and landed["after_s"] < 20


def test_a_run_directory_that_fills_in_flight_costs_the_records_not_the_flight(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(disk)],
                                           capture_output=True).returncode != 0:
        pytest.skip("needs root to mount a small tmpfs")
    try:
        cfg, run = scenario_copy(tmp_path), disk / "run"
        p, out = _start(cfg, run, out=tmp_path / "run.txt")
        try:
            _after_start(out, FAULT_AT_S)
            # the disk fills in flight; unbuffered: a buffered file's close would flush its last, partial block
            # into the full disk and raise ENOSPC out of the `with` (it did, in one CI run)
            with open(disk / "filler", "wb", buffering=0) as f:
                try:
                    while True:
                        f.write(b"\0" * (1 << 20))
                except OSError:
                    pass
            code = p.wait(120)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        text = out.read_text()
        assert code == 1, text[-4000:]
        assert "Traceback" not in text and "killed by" not in text and "exited with code" not in text
        assert "FAILED" in text and ("records" in text.split("FAILED")[-1])
        assert "every vehicle is down" in text and "still armed" not in text and "not down" not in text
    finally:
        subprocess.run(["umount", "-l", str(disk)])


def test_a_killed_launcher_takes_every_child_within_1_s(tmp_path):
    cfg, run = scenario_copy(tmp_path), tmp_path / "run"
    p, out = _start(cfg, run)
    try:
        _after_start(out, 2.0)
        assert len(processes_mentioning(str(cfg))) >= 10
        p.kill()  # SIGKILL: no clean-up code runs in the launcher
        p.wait()
        gone = time.monotonic()
        assert wait_for(lambda: processes_mentioning(str(cfg)) == [], 5), [_cmdline(q)[-90:] for q in
                                                                           processes_mentioning(str(cfg))]
        assert time.monotonic() - gone <= 1.0
    finally:
        for pid in processes_mentioning(str(cfg)):
            os.kill(pid, signal.SIGKILL)
