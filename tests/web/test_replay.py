"""Replay of a run directory: a small run made here (records, summary, scenario), shown at chosen times."""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from gcs.scenario.records import AgentTable, agent_csv_path, write_table
from gcs.scenario.run_records import write_run_records
from gcs.report.run_data import ReportError
from gcs.scenario import load_scenario
from gcs.web.replay import ReplaySource, loop_rate
from gcs.web.view import Playback

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
T0 = 1_700_000_000.0
ERR = 0.05  # every vehicle flies 5 cm east of its slot; its estimate is exact


def table(scenario, agent_id, t_rel):
    f = np.array(scenario.agent(agent_id).offset_m)
    p0 = np.array([scenario.leader.trajectory.sample(t)[0] for t in t_rel])
    n = len(t_rel)
    col = lambda v: np.full(n, v)  # noqa: E731
    return AgentTable(t_wall=T0 + t_rel, t_state=T0 + t_rel, phase=col("flying"), mode=col("OFFBOARD"),
                      armed=col(True), engaged=t_rel >= 0, p=f + p0 + [ERR, 0, 0], v=np.zeros((n, 3)), p_hat=f + p0,
                      v_hat=np.zeros((n, 3)), eta=np.zeros((n, 3)), eta_d=np.zeros((n, 3)), thrust=col(0.5),
                      state_age_ms=col(1.0), period_ms=col(10.0), n_neighbours_fresh=col(1), leader_fresh=col(True))


def make_run(tmp_path, record_docs=True, columnar=False):
    run = tmp_path / "run"
    run.mkdir()
    shutil.copyfile(CONFIG, run / "scenario.yaml")
    sc = load_scenario(CONFIG)
    if columnar:  # one agents.npz, as a large swarm's run keeps them (every agent flies to the end)
        tables = {i: table(sc, i, np.arange(-1.0, 3.0, 0.01)) for i in (1, 2, 3, 4)}
        write_run_records(run, tables, {i: {} for i in tables}, per_agent=False)
    for i in () if columnar else (1, 2, 3, 4):
        end = 0.2 if i == 4 else 3.0  # agent 4's process dies 0.2 s after the start
        write_table(agent_csv_path(run, i), table(sc, i, np.arange(-1.0, end, 0.01)))
    ring = [[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]]
    v2 = {"version": 2, "ids": [1, 2, 3, 4], "W": ring, "B": [0, 0, 1, 0], "forced": False, "observer_gains": {}}
    changes = [{"version": 1, "published_wall": T0 - 5, "apply_latency_ms": {str(i): 2.0 for i in (1, 2, 3, 4)},
                "doc": {**v2, "version": 1, "B": [1, 0, 0, 0]}},
               {"version": 2, "published_wall": T0 + 1.0, "apply_latency_ms": {"1": 12.0, "2": 30.0, "3": 8.0},
                "doc": v2 if record_docs else None}]
    summary = {"t0_wall": T0, "topology": {"changes": changes, "final": {"doc": v2 if record_docs else None}}}
    (run / "summary.json").write_text(json.dumps(summary))
    return run


def frame(src, t):
    return json.loads(src.frame(1, Playback(t)))


def topology(src, t):
    return json.loads(src.topology_message(Playback(t)))


def test_a_frame_shows_each_vehicle_its_slot_the_leader_and_their_errors(tmp_path):
    src = ReplaySource(make_run(tmp_path))
    assert src.t_range == pytest.approx((-1.0, 2.99))
    f = frame(src, 0.5)
    p0 = src.sc.leader.trajectory.sample(0.5)[0]
    assert f["flight_t"] == 0.5 and f["leader"] == pytest.approx(p0, abs=1e-3)
    by_id = {a["id"]: a for a in f["agents"]}
    assert sorted(by_id) == [1, 2, 3, 4]  # agent 4 stopped at 0.2 s: drawn until it has been gone 1 s
    for i, a in by_id.items():
        assert a["form"] == pytest.approx(ERR, abs=2e-3) and a["obs"] == pytest.approx(0.0, abs=2e-3)
        assert a["slot"] == pytest.approx(np.array(src.sc.agent(i).offset_m) + p0, abs=1e-3)
        assert a["topo"] == 1 and a["mode"] == "OFFBOARD" and a["hz"] == pytest.approx(100.0)
    assert sorted(a["id"] for a in frame(src, 1.5)["agents"]) == [1, 2, 3]


def test_a_large_swarms_columnar_records_replay_like_the_csvs(tmp_path):
    run = make_run(tmp_path, columnar=True)
    src = ReplaySource(run)
    assert (src.run_dir / "agents.npz").exists() and not agent_csv_path(src.run_dir, 1).exists()
    f = frame(src, 1.5)
    assert sorted(a["id"] for a in f["agents"]) == [1, 2, 3, 4]
    for a in f["agents"]:
        assert a["form"] == pytest.approx(ERR, abs=2e-3) and a["mode"] == "OFFBOARD"
    (run / "agents.npz").write_bytes((run / "agents.npz").read_bytes()[:500])  # cut short
    with pytest.raises(ReportError, match="the records cannot be read"):
        ReplaySource(run)


def test_the_graph_follows_the_run_versions_acknowledgements_and_losses(tmp_path):
    src = ReplaySource(make_run(tmp_path))
    before = topology(src, 0.9)
    assert before["version"] == 1 and before["pins"] == [{"to": 1, "b": 1.0}]
    just_after = topology(src, 1.02)  # agents 1 and 3 have acknowledged v2 (12 and 8 ms), agent 2 not yet (30 ms)
    assert just_after["version"] == 2 and just_after["pins"] == [{"to": 3, "b": 1.0}]
    assert just_after["applied"] == {"1": 2, "2": 1, "3": 2, "4": 1}
    assert just_after["latency_ms"] == {"1": 12.0, "3": 8.0}
    assert just_after["lost"]["agent"] == [] and just_after["alive"]["agent"] == [1, 2, 3, 4]
    later = topology(src, 2.5)
    assert later["lost"]["agent"] == [4] and later["alive"]["agent"] == [1, 2, 3]
    assert later["cut_off_alive"] == []  # 3 -> 2 -> 1 still reach everyone alive
    assert {a["id"]: a["topo"] for a in frame(src, 2.5)["agents"]} == {1: 2, 2: 2, 3: 2}


def test_history_refills_the_plot_window_before_a_seek(tmp_path):
    src = ReplaySource(make_run(tmp_path))
    h = json.loads(src.history(Playback(2.0)))["agents"]
    assert sorted(h) == ["1", "2", "3", "4"]
    t = h["1"]["t"]
    assert t[0] == pytest.approx(-1.0) and t[-1] < 2.0 and len(t) == pytest.approx(30, abs=1)
    assert h["1"]["form"][5] == pytest.approx(ERR, abs=2e-3) and len(h["1"]["p"][0]) == 3
    assert h["4"]["t"][-1] <= 0.2


def test_an_older_run_without_recorded_documents_draws_the_last_known_graph_and_says_so(tmp_path):
    src = ReplaySource(make_run(tmp_path, record_docs=False))
    t = topology(src, 2.0)
    assert t["version"] == 1 and t["pins"] == [{"to": 1, "b": 1.0}]
    assert "did not record the graph of v2" in t["notes"][0]


def test_a_directory_that_is_not_a_finished_run_is_refused(tmp_path):
    with pytest.raises(ReportError, match="no summary.json"):
        ReplaySource(tmp_path)


def test_loop_rate_is_the_mean_rate_over_the_last_periods():
    rates = loop_rate(np.array([np.nan] + [10.0] * 150 + [20.0] * 150))
    assert rates[0] == 0.0 and rates[100] == pytest.approx(100.0) and rates[-1] == pytest.approx(50.0)
