"""`gcs up` end to end: real simvehicles, agents and leader over real UDP and Zenoh on 127.0.0.1."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from .conftest import ROOT, processes_mentioning, scenario_copy, wait_for  # noqa: F401

pytestmark = pytest.mark.integration


FLIGHT_S = 10.0


@pytest.fixture(scope="module")
def square4_run(tmp_path_factory):
    """One real flight of the paper's scenario, shared by the tests that read it."""
    tmp_path = tmp_path_factory.mktemp("square4")
    cfg = scenario_copy(tmp_path, land_speed_mps=None)  # as the quick start flies it
    run_dir = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(FLIGHT_S), "--run-dir",
                          str(run_dir)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    return cfg, run_dir, p.returncode, out, err


def test_square4_flies_the_paper_formation(square4_run):
    cfg, run_dir, code, out, err = square4_run
    summary = json.loads((run_dir / "summary.json").read_text())
    assert code == 0, (out[-3000:], err[-3000:], summary.get("failures"))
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
    import numpy as np
    from gcs.scenario.records import read_table
    with np.load(run_dir / "agents.npz") as data:  # the companion: every agent's rows, the CSVs' columns
        agent, p_z = data["agent"], data["p_z"]
    assert sorted(set(agent.tolist())) == [1, 2, 3, 4]
    np.testing.assert_allclose(p_z[agent == 3], read_table(run_dir / "agent_3.csv").p[:, 2], atol=1e-5)
    assert "PASSED" in out and "OFFBOARD" in out  # the live table and the verdict
    assert processes_mentioning(str(cfg)) == []


def test_ctrl_c_mid_flight_lands_and_leaves_no_process(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "60", "--run-dir", str(run_dir), marker=str(cfg))
    assert wait_for(lambda: (run_dir / "logs").exists() and len(processes_mentioning(str(cfg))) >= 10, 20)
    assert wait_for(lambda: any("flying" in line for line in _log_lines(run_dir / "logs" / "agent-2.log")), 30)
    os.killpg(p.pid, signal.SIGINT)  # what a terminal's Ctrl-C does: the whole foreground process group
    out, err = p.communicate(timeout=60)
    assert p.returncode != 0  # interrupted runs do not pass
    summary = json.loads((run_dir / "summary.json").read_text())
    assert all(a["final_phase"] == "done" for a in summary["agents"]), summary["agents"]  # landed, disarmed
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
    cfg = scenario_copy(tmp_path, mutate=lambda r: r["control"]["observer"].update(k4=1))
    run_dir = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "gcs", "up", str(cfg), "--run-dir", str(run_dir)], cwd=ROOT,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert str(cfg) in r.stderr and "control.observer" in r.stderr and "k4" in r.stderr
    assert not run_dir.exists()
    assert processes_mentioning(str(cfg)) == []


def _log_lines(path):
    try:
        return path.read_text().splitlines()
    except OSError:
        return []


def test_gcs_sim_agrees_with_gcs_up(square4_run, tmp_path):
    """The same scenario offline: settle times within 0.5 s, steady error within 2 cm (issue 6)."""
    cfg, run_dir, code, _, _ = square4_run
    assert code == 0
    up = {a["id"]: a for a in json.loads((run_dir / "summary.json").read_text())["agents"]}
    sim_dir = tmp_path / "sim"
    r = subprocess.run([sys.executable, "-m", "gcs", "sim", str(cfg), "--duration", str(FLIGHT_S), "--run-dir",
                        str(sim_dir)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    sim = {a["id"]: a for a in json.loads((sim_dir / "summary.json").read_text())["agents"]}
    for i in range(1, 5):
        assert abs(sim[i]["settle_time_0p1_s"] - up[i]["settle_time_0p1_s"]) < 0.5, (i, sim[i], up[i])
        assert abs(sim[i]["steady_max_m"] - up[i]["steady_max_m"]) < 0.02, (i, sim[i], up[i])
        assert abs(sim[i]["steady_rms_m"] - up[i]["steady_rms_m"]) < 0.02


def test_every_vehicle_leaves_a_ulog_that_agrees_with_its_agents_view(square4_run):
    """The vehicle's true state (its ULog) and what its agent measured (the CSV, ENU about the origin) are the
    same flight: the highest point of each agrees to a few centimetres, and the vehicle ends landed."""
    import numpy as np
    pyulog = pytest.importorskip("pyulog")
    from gcs.scenario.loader import load_scenario
    from gcs.scenario.records import read_table
    cfg, run_dir, _, _, _ = square4_run
    sc = load_scenario(cfg)
    for i in range(1, 5):
        log = pyulog.ULog(str(run_dir / f"vehicle_{i}.ulg"))
        lp = log.get_dataset("vehicle_local_position").data
        assert len(lp["z"]) >= 10 * FLIGHT_S  # PX4's 10 Hz, over the whole flight
        up_m = -lp["z"] + sc.agent(i).spawn_m[2]  # NED about the spawn point -> height
        table = read_table(run_dir / f"agent_{i}.csv")
        assert abs(up_m.max() - np.nanmax(table.p[:, 2])) < 0.05
        assert up_m[-1] < 0.2 and log.get_dataset("vehicle_status").data["arming_state"][-1] == 1  # down, disarmed


def test_tlogs_of_every_agent_link_are_readable_by_pymavlink(square4_run):
    _, run_dir, _, _, _ = square4_run
    from pymavlink import mavutil

    for i in range(1, 5):
        log = mavutil.mavlink_connection(str(run_dir / f"agent_{i}.tlog"))
        kinds = set()
        while (msg := log.recv_match()) is not None:
            kinds.add(msg.get_type())
        log.close()
        assert {"HEARTBEAT", "LOCAL_POSITION_NED", "SET_ATTITUDE_TARGET", "COMMAND_ACK"} <= kinds


def test_safety_breach_switches_to_hold_and_is_reported(tmp_path, launch):
    cfg = scenario_copy(tmp_path, mutate=lambda r: r.update(safety={"ceiling_m": 1.5, "action": "hold"}))
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "5", "--run-dir", str(run_dir), marker=str(cfg))
    out, _ = p.communicate(timeout=90)
    assert p.returncode != 0
    summary = json.loads((run_dir / "summary.json").read_text())
    for a in summary["agents"]:
        assert "safety: altitude" in (a["failure"] or ""), a
    assert "HOLD" in (run_dir / "logs" / "agent-1.log").read_text()
    csv = (run_dir / "agent_1.csv").read_text()
    assert ",safety,HOLD," in csv  # the vehicle showed HOLD while the agent stopped streaming


def test_a_signed_swarm_in_the_global_frame_flies(tmp_path, launch, monkeypatch):
    """The configuration for real PX4: MAVLink 2 signing required, positions from GLOBAL_POSITION_INT."""
    monkeypatch.setenv("SWARMLINK_MAVLINK_KEY", "integration-test passphrase")
    cfg = scenario_copy(tmp_path, mutate=lambda r: (r["mavlink"].update(signing={"mode": "required"}),
                                                    r["control"].update(frame="global")))
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "6", "--run-dir", str(run_dir), marker=str(cfg))
    out, err = p.communicate(timeout=120)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 0, (out[-2000:], summary["failures"])
    for i in range(1, 5):
        facts = json.loads((run_dir / f"agent_{i}.json").read_text())
        assert facts["mavlink"]["bad_signature"] == 0 and facts["mavlink"]["received"] > 500
        assert abs(facts["hover_thrust_estimate"] - facts["hover_thrust_configured"]) < 0.05
    assert "bad_signature" not in (run_dir / "logs" / "vehicle-1.log").read_text()


def test_an_agent_whose_vehicle_link_goes_silent_stops_streaming_and_resumes(tmp_path, launch):
    """A vehicle link that goes silent (the process is frozen, not gone): the agent must not keep flying
    on frozen state. It stops streaming (an outage); when the vehicle is back it re-engages on its own."""
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "8", "--run-dir", str(run_dir), marker=str(cfg))
    logs = run_dir / "logs"
    assert wait_for(lambda: "formation control engaged" in "".join(_log_lines(logs / "agent-2.log")), 30)
    (pid,) = [q for q in processes_mentioning(str(cfg)) if "simvehicle" in _cmd(q) and "--id 2" in _cmd(q)]
    os.kill(pid, signal.SIGSTOP)
    try:
        assert wait_for(lambda: "link outage" in "".join(_log_lines(logs / "agent-2.log")), 3)
        time.sleep(1.5)  # frozen for longer than COM_OF_LOSS_T: the vehicle will fail over when it runs again
    finally:
        os.kill(pid, signal.SIGCONT)
    assert wait_for(lambda: "re-engaged" in "".join(_log_lines(logs / "agent-2.log")), 10)
    out, _ = p.communicate(timeout=90)
    summary = json.loads((run_dir / "summary.json").read_text())
    by_id = {a["id"]: a for a in summary["agents"]}
    [outage] = by_id[2]["outages"]
    assert outage["resumed"] is not None and outage["resumed"] > outage["start"] and by_id[2]["failure"] is None
    assert by_id[1]["final_phase"] == "done" and by_id[2]["final_phase"] == "done"  # all landed in the end
    assert processes_mentioning(str(cfg)) == []


def _cmd(pid: int) -> str:
    try:
        return open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()
    except OSError:
        return ""
