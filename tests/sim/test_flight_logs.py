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
    assert write_flight_logs(sc, result, tmp_path) == []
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
    assert write_flight_logs(sc, simulate(sc, 0.5), tmp_path) == []
    log = pyulog.ULog(str(flight_log_path(tmp_path, 300)))
    assert log.initial_parameters["MAV_SYS_ID"] == 300
    assert set(log.get_dataset("vehicle_status").data["system_id"]) == {0}
    assert set(pyulog.ULog(str(flight_log_path(tmp_path, 3))).get_dataset("vehicle_status").data["system_id"]) == {3}
