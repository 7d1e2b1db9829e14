"""`gcs up` end to end: real simvehicles, agents and leader over real UDP and Zenoh on 127.0.0.1."""
from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from .conftest import ROOT, processes_mentioning, scenario_copy, wait_for

pytestmark = pytest.mark.integration


def test_square4_flies_the_paper_formation(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "10", "--run-dir", str(run_dir), marker=str(cfg))
    out, err = p.communicate(timeout=120)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 0, (out[-3000:], err[-3000:], summary.get("failures"))
    assert summary["passed"]
    by_id = {a["id"]: a for a in summary["agents"]}
    assert set(by_id) == {1, 2, 3, 4}
    for a in by_id.values():  # including agents 2-4, which never hear the leader
        assert a["settle_time_0p1_s"] is not None and a["settle_time_0p1_s"] <= 5.0
        assert a["steady_max_m"] < 0.1
        assert a["observer_rms_m"] < 0.05
        assert a["final_phase"] == "done"  # landed and disarmed
    for i in range(1, 5):
        assert (run_dir / f"agent_{i}.csv").stat().st_size > 10_000
    assert "PASSED" in out and "OFFBOARD" in out  # the live table and the verdict
    assert processes_mentioning(str(cfg)) == []


def test_ctrl_c_mid_flight_lands_and_leaves_no_process(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "60", "--run-dir", str(run_dir), marker=str(cfg))
    assert wait_for(lambda: (run_dir / "logs").exists() and len(processes_mentioning(str(cfg))) >= 10, 20)
    assert wait_for(lambda: any("flying" in line for line in _log_lines(run_dir / "logs" / "agent-2.log")), 30)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode != 0  # interrupted runs do not pass
    assert wait_for(lambda: processes_mentioning(str(cfg)) == [], 5), processes_mentioning(str(cfg))
    assert (run_dir / "summary.json").exists()
    assert "landing" in _log_lines(run_dir / "logs" / "agent-1.log")[-20:].__str__()


def test_killed_launcher_takes_its_children_with_it(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    p = launch("up", str(cfg), "--duration", "60", "--run-dir", str(tmp_path / "run"), marker=str(cfg))
    assert wait_for(lambda: len(processes_mentioning(str(cfg))) >= 10, 20)
    p.kill()  # SIGKILL: no clean-up code runs in the launcher
    p.wait()
    assert wait_for(lambda: processes_mentioning(str(cfg)) == [], 10), processes_mentioning(str(cfg))


def test_bad_scenario_fails_before_anything_starts(tmp_path):
    cfg = scenario_copy(tmp_path, mutate=lambda r: r["control"]["observer"].update(k3=1))
    run_dir = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "gcs", "up", str(cfg), "--run-dir", str(run_dir)], cwd=ROOT,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert str(cfg) in r.stderr and "control.observer" in r.stderr and "k3" in r.stderr
    assert not run_dir.exists()
    assert processes_mentioning(str(cfg)) == []


def _log_lines(path):
    try:
        return path.read_text().splitlines()
    except OSError:
        return []
