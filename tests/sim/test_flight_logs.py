"""`gcs sim` leaves the flight log of every vehicle it flew, as `gcs up` does: PX4's ULog of the true state the
engine flew (not what the agents saw), at PX4's logging rates, read by pyulog."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.control.frames import enu_to_ned
from gcs.mavlink.flight_log import flight_log_path
from gcs.scenario import load_scenario
from gcs.scenario.template import scenario_text
from gcs.scenario.generate import TopologyRule
from gcs.sim.engine import simulate
from gcs.sim.flight_logs import write_flight_logs

pyulog = pytest.importorskip("pyulog")
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def test_each_simulated_vehicle_logs_its_true_state(tmp_path):
    sc = load_scenario(CONFIG, ["vehicle.noise.position_m=0.05"])  # what the agents saw differs from the truth
    result = simulate(sc, 3.0)
    assert write_flight_logs(sc, result, tmp_path).problems == []
    for i, a in enumerate(sc.agents):
        lp = pyulog.ULog(str(flight_log_path(tmp_path, a.id))).get_dataset("vehicle_local_position").data
        k = np.round(lp["timestamp"] / 1e6 / (result.t[1] - result.t[0])).astype(int)
        assert len(k) == 30
        want = enu_to_ned(result.body_p[k, i] - sc.spawns[i])
        np.testing.assert_allclose(np.column_stack([lp["x"], lp["y"], lp["z"]]), want, atol=1e-5)
        seen = enu_to_ned(result.p[k, i] - sc.spawns[i])
        assert np.abs(seen - want).max() > 0.01  # the truth, not the noisy view


def test_gcs_sim_at_a_hundred_agents_writes_the_records_the_logs_and_run_mcap_and_the_report_reads_them(tmp_path):
    """Issue 28: one record format, a ULog per vehicle and run.mcap at any N; `gcs report` reads all three."""
    mcap_reader = pytest.importorskip("mcap.reader")
    from gcs.cli import main
    from gcs.report.cli_report import run_report
    from gcs.report.mcap_export import MCAP_FILE
    path = tmp_path / "grid100.yaml"
    path.write_text(scenario_text("grid100", 100, "grid", 4.0, TopologyRule("k-nearest", 3), "scenario new"))
    sc = load_scenario(path)
    run = tmp_path / "run"
    assert main(["sim", str(path), "--duration", "2", "--run-dir", str(run)]) in (0, 1)  # gcs sim, in this process
    assert len(list(run.glob("vehicle_*.ulg"))) == 100 and (run / "agents.npz").exists()
    last = pyulog.ULog(str(flight_log_path(run, sc.agents[-1].id)))
    assert last.initial_parameters["MAV_SYS_ID"] == sc.agents[-1].id
    with open(run / MCAP_FILE, "rb") as f:
        topics = {c.topic for c in mcap_reader.make_reader(f).get_summary().channels.values()}
    assert {f"/agent/{i}/pose" for i in sc.ids} <= topics and "/scene" in topics
    written = run_report(run, figures=())  # report.md alone: the figures at 100 agents are tests/report's
    md = written[-1].read_text()
    assert "## The vehicles' own logs" in md
    assert sum(line.startswith("| ") and line.split("|")[1].strip().isdigit() for line in md.splitlines()) >= 100


def test_a_vehicle_beyond_mavlinks_255_system_ids_still_gets_its_log(tmp_path):
    """gcs sim flies any id; vehicle_status.system_id is a uint8 (PX4's): 0 there, the id in the name and MAV_SYS_ID."""
    sc = load_scenario(CONFIG, ["agents.3.id=300"])
    assert write_flight_logs(sc, simulate(sc, 0.5), tmp_path).problems == []
    log = pyulog.ULog(str(flight_log_path(tmp_path, 300)))
    assert log.initial_parameters["MAV_SYS_ID"] == 300
    assert set(log.get_dataset("vehicle_status").data["system_id"]) == {0}
    assert set(pyulog.ULog(str(flight_log_path(tmp_path, 3))).get_dataset("vehicle_status").data["system_id"]) == {3}


def test_the_poses_gcs_sim_logged_are_what_reading_its_logs_back_gives_and_run_mcap_is_the_same(tmp_path):
    """run.mcap of `gcs sim` takes the vehicles' poses as their flight logs' writer logged them, not read back from
    10,000 files: the same values to the bit (each in its logged type), so the same run.mcap."""
    from gcs.report.mcap_export import MCAP_FILE, write_run_mcap
    from gcs.report.true_poses import TruePoses
    from gcs.sim.engine import SIM_EPOCH
    from gcs.sim.run import fly_and_write
    sc = load_scenario(CONFIG, ["vehicle.noise.position_m=0.05"])
    flown = fly_and_write(sc, 3.0, tmp_path, str(CONFIG), ("vehicle.noise.position_m=0.05",))
    assert sorted(flown.logged_poses) == list(sc.ids)
    for a, spawn in zip(sc.agents, sc.spawns):
        kept = TruePoses.of_log(flown.logged_poses[a.id], spawn, SIM_EPOCH)
        read = TruePoses.read(flight_log_path(tmp_path, a.id), spawn, SIM_EPOCH)
        assert len(kept.t_s) == 30 and len(kept.q_t) == 60
        for mine, theirs in ((kept.t_s, read.t_s), (kept.p, read.p), (kept.q_t, read.q_t), (kept.q, read.q)):
            assert mine.dtype == theirs.dtype and np.array_equal(mine, theirs)
    from_files = write_run_mcap(tmp_path).read_bytes()
    assert write_run_mcap(tmp_path, logged_poses=flown.logged_poses).read_bytes() == from_files
    assert (tmp_path / MCAP_FILE).stat().st_size > 10_000
