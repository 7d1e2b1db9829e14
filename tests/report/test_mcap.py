"""run.mcap: one channel per agent stream, Foxglove's schemas, the numbers the run flew (the vehicles' true poses
from their flight logs, the slots p0(t) + f_i, the errors), every topology version at its time."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.report.mcap_export import MCAP_FILE, mcap_rate_hz, write_run_mcap
from gcs.scenario import load_scenario
from gcs.sim.engine import simulate
from gcs.sim.run import run_sim

mcap_reader = pytest.importorskip("mcap.reader")
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
DURATION_S = 3.0


def _messages(path: Path) -> tuple[dict, dict[str, list]]:
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        by_topic: dict[str, list] = {}
        for schema, channel, message in reader.iter_messages():
            by_topic.setdefault(channel.topic, []).append((schema.name, message))
    return {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}, by_topic


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    sc = load_scenario(CONFIG)
    run_sim(sc, DURATION_S, d, str(CONFIG))
    write_run_mcap(d)
    return sc, d


def test_every_agent_stream_and_the_scene_has_its_channel_and_schema(sim_run):
    sc, d = sim_run
    schemas, _ = _messages(d / MCAP_FILE)
    want = {"/leader": "foxglove.PoseInFrame", "/scene": "foxglove.SceneUpdate", "/topology": "swarmlink.Topology",
            "/links": "swarmlink.LinkStats"}
    for i in sc.ids:
        want |= {f"/agent/{i}/pose": "foxglove.PoseInFrame", f"/agent/{i}/estimate": "foxglove.PoseInFrame",
                 f"/agent/{i}/state": "swarmlink.AgentState"}
    assert schemas == want


def test_the_state_is_the_flight_the_vehicles_logged(sim_run):
    sc, d = sim_run
    result = simulate(sc, DURATION_S)  # deterministic: the same flight
    _, by_topic = _messages(d / MCAP_FILE)
    for k, a in enumerate(sc.agents):
        states = [(m.log_time / 1e9, json.loads(m.data)) for _, m in by_topic[f"/agent/{a.id}/state"]]
        assert len(states) == pytest.approx(DURATION_S * mcap_rate_hz(sc.n), abs=2)
        for t, st in states[5:]:  # after the first logged samples of the vehicles
            tick = int(round(t / (result.t[1] - result.t[0])))
            np.testing.assert_allclose(st["p"], result.body_p[tick, k], atol=0.01)  # interpolated at 10 Hz
            p0 = sc.leader.trajectory.sample(t)[0]
            np.testing.assert_allclose(st["slot"], p0 + np.array(a.offset_m), atol=1e-9)
            assert st["formation_error_m"] == pytest.approx(np.linalg.norm(np.subtract(st["p"], st["slot"])))


def test_a_topology_schedule_shows_each_version_at_its_time(tmp_path):
    sc = load_scenario(CONFIG, ["topology_schedule=[{at_s: 1.0, leader: [1, 2]}]"])
    run_sim(sc, 2.0, tmp_path, str(CONFIG), ("topology_schedule=[{at_s: 1.0, leader: [1, 2]}]",))
    write_run_mcap(tmp_path)
    _, by_topic = _messages(tmp_path / MCAP_FILE)
    versions = [(m.log_time / 1e9, json.loads(m.data)) for _, m in by_topic["/topology"]]
    assert [v["version"] for _, v in versions] == [1, 2]
    assert versions[1][0] == pytest.approx(1.0, abs=1 / mcap_rate_hz(sc.n))
    assert versions[0][1]["B"] == [1.0, 0.0, 0.0, 0.0] and versions[1][1]["B"] == [1.0, 1.0, 0.0, 0.0]


def test_a_large_swarm_is_sampled_less_often():
    assert mcap_rate_hz(4) == 20.0 and mcap_rate_hz(100) == 10.0 and mcap_rate_hz(10_000) == 1.0


def test_without_flight_logs_the_pose_is_what_the_agent_measured(tmp_path):
    from gcs.scenario.run_records import RunRecords
    sc = load_scenario(CONFIG, ["vehicle.noise.position_m=0.05"])
    run_sim(sc, 1.0, tmp_path, str(CONFIG), ("vehicle.noise.position_m=0.05",))
    for log in tmp_path.glob("vehicle_*.ulg"):
        log.unlink()
    write_run_mcap(tmp_path)
    _, by_topic = _messages(tmp_path / MCAP_FILE)
    table = RunRecords(tmp_path).table(1)
    for m in [m for _, m in by_topic["/agent/1/state"]][2:]:
        k = int(np.searchsorted(table.t_state, m.log_time / 1e9, side="right")) - 1
        np.testing.assert_allclose(json.loads(m.data)["p"], table.p[k], atol=1e-9)


def test_the_foxglove_layout_in_the_repo_shows_channels_a_run_has(sim_run):
    sc, d = sim_run
    layout = json.loads((Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json").read_text())
    schemas, _ = _messages(d / MCAP_FILE)
    shown = set(layout["configById"]["3D!swarm"]["topics"])
    plotted = {p["value"].split(".")[0] for k, c in layout["configById"].items() if k.startswith("Plot!")
               for p in c["paths"]}
    assert shown | plotted <= set(schemas)
    fields = {p["value"].split(".", 1)[1] for k, c in layout["configById"].items() if k.startswith("Plot!")
              for p in c["paths"]}
    _, by_topic = _messages(d / MCAP_FILE)
    assert fields <= set(json.loads(by_topic["/agent/1/state"][0][1].data))


def test_a_run_that_never_started_exports_on_its_own_clock(tmp_path):
    """No synchronised start (the gate refused, the launcher was stopped): times count from the first row."""
    sc = load_scenario(CONFIG)
    run_sim(sc, 1.0, tmp_path, str(CONFIG))
    summary = json.loads((tmp_path / "summary.json").read_text())
    summary.pop("t0_wall", None)
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    write_run_mcap(tmp_path)
    _, by_topic = _messages(tmp_path / MCAP_FILE)
    times = [m.log_time for _, m in by_topic["/agent/1/state"]]
    assert times and min(times) >= 0 and times == sorted(times)


def test_an_export_that_fails_costs_the_file_not_the_run(tmp_path, caplog):
    from gcs.report.mcap_export import export_run_mcap
    assert export_run_mcap(tmp_path) is None  # not a run directory
    assert "no run.mcap written" in caplog.text
