import gc
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.scenario import ScenarioError, load_scenario
from gcs.scenario.generate import TopologyRule
from gcs.scenario.template import scenario_text

SQUARE4 = Path("configs/square4.yaml")


def write(tmp_path: Path, mutate) -> Path:
    raw = yaml.safe_load(SQUARE4.read_text())
    mutate(raw)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_square4_is_section_iv():
    s = load_scenario(SQUARE4)
    np.testing.assert_allclose(s.offsets, [[4, 0, 0], [0, 4, 0], [-4, 0, 0], [0, -4, 0]])
    np.testing.assert_allclose(s.topology.b, [1, 0, 0, 0])
    assert s.topology.w[0, 1] == s.topology.w[1, 2] == s.topology.w[2, 3] == s.topology.w[3, 0] == 1
    m = s.agents[0].vehicle.model
    assert m.mass_kg == 1.7 and m.gravity_mps2 == 9.8
    np.testing.assert_allclose(m.inertia_kgm2, [4e-3, 4e-3, 8.4e-3])
    np.testing.assert_allclose(m.drag_ns_per_m, [5.67e-4] * 3)
    g = s.control.position_gains
    assert (g.alpha, g.beta, g.k1, g.k2) == (2.0, 0.5, 5.0, 0.5)
    ga = s.agents[0].vehicle.attitude_gains
    assert (ga.alpha, ga.beta, ga.k1, ga.k2) == (2.0, 0.5, 5.0, 0.1)
    # spawned on the ground under the slots: f_i + p0(0), z = 0, with p0(0) = (0, 1, 3)
    np.testing.assert_allclose(s.spawns, [[4, 1, 0], [0, 5, 0], [-4, 1, 0], [0, -3, 0]])
    p0, v0, _ = s.leader.trajectory.sample(2.0)
    np.testing.assert_allclose(p0, [np.sin(1.0), np.cos(1.0), 3.0])


@pytest.mark.parametrize(
    "mutate, key, expected",
    [
        (lambda r: r["control"].update(rate_hzz=100), "control", "unknown key(s) ['rate_hzz']"),
        (lambda r: r["control"]["observer"].update(k1="fast"), "control.observer.k1", "expected a finite number"),
        (lambda r: r["agents"][1].update(offset_m=[1, 2]), "agents[1].offset_m", "expected a list of 3"),
        (lambda r: r["topology"].update(W=[[0, 1], [1, 0]]), "topology.W", "expected shape (4, 4)"),
        (lambda r: r["topology"].update(B=[0, 0, 0, 0]), "topology", "agents [1, 2, 3, 4] cannot be reached"),
        (lambda r: r["leader"]["trajectory"].update(type="spiral"), "leader.trajectory.type", "expected one of"),
        (lambda r: r["vehicle"].update(hover_thrust=1.5), "vehicle", "hover_thrust must be in (0, 1)"),
        (lambda r: r["vehicle"]["attitude_gains"].update(beta=2), "vehicle.attitude_gains", "beta must be in (0, 1)"),
        (lambda r: r.pop("leader"), "leader", "is required"),
        (lambda r: r["control"].update(yaw_deg=400), "control.yaw_deg", "expected a yaw within +-360 degrees"),
    ],
)
def test_bad_scenarios_name_file_key_and_expectation(tmp_path, mutate, key, expected):
    path = write(tmp_path, mutate)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert str(path) in msg and key in msg and expected in msg, msg


def test_ring_cut_names_the_cut_off_agents(tmp_path):
    def cut(r):
        r["topology"]["W"][3][0] = 0  # agent 4 no longer hears agent 1: 4, 3, 2 lose the leader
    with pytest.raises(ScenarioError, match=r"agents \[2, 3, 4\] cannot be reached"):
        load_scenario(write(tmp_path, cut))


def test_overrides_apply_and_are_validated():
    s = load_scenario(SQUARE4, ["control.observer.k1=10", "leader.trajectory.radius_m=2"])
    assert s.control.observer.k1 == 10
    with pytest.raises(ScenarioError, match=r"control\.observer\.k1: expected a number > 0"):
        load_scenario(SQUARE4, ["control.observer.k1=-1"])


def test_not_yaml(tmp_path):
    p = tmp_path / "x.yaml"
    p.write_text("a: [1, 2\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(p)


def test_mavlink_limits_apply_only_to_flown_swarms(tmp_path):
    from gcs.scenario.loader import check_flyable

    def big(r):
        r["agents"] = [{"id": i, "offset_m": [float(i), 0.0, 0.0]} for i in range(1, 301)]
        r["topology"] = {"edges": [[i, i - 1, 1.0] for i in range(2, 301)], "pins": [1]}  # a chain from agent 1
    s = load_scenario(write(tmp_path, big))  # fine for gcs sim
    assert s.n == 300
    with pytest.raises(ScenarioError, match=r"system ids go up to 254.*ranges .* overlap"):
        check_flyable(s)


def _collections_during(action) -> int:
    """How many cyclic garbage collections started while `action()` ran."""
    count = [0]

    def counted(phase: str, info: dict) -> None:
        count[0] += phase == "start"

    gc.callbacks.append(counted)
    try:
        action()
    finally:
        gc.callbacks.remove(counted)
    return count[0]


def test_a_large_load_runs_no_garbage_collection_and_leaves_the_collector_as_it_was(tmp_path):
    """A 1000-agent file is ~20,000 YAML nodes all alive until the load ends: each collection during the load
    would scan them all again (most of a 10,000-agent file's load time, bench/bench_load.py). With the collector
    running, this load starts ~67 collections; paused, only the one its allocations are owed once it is back on."""
    path = tmp_path / "big.yaml"
    path.write_text(scenario_text("big", 1000, "grid", 4.0, TopologyRule("k-nearest", 3), "scenario new"))
    assert gc.isenabled()
    assert _collections_during(lambda: load_scenario(path)) <= 1
    assert gc.isenabled()
    bad = tmp_path / "bad.yaml"
    bad.write_text(path.read_text().replace("rate_hz: 100", "rate_hz: -1", 1))
    with pytest.raises(ScenarioError):
        load_scenario(bad)
    assert gc.isenabled()  # back on after a refused file too
    gc.disable()
    try:
        load_scenario(path)
        assert not gc.isenabled()  # a caller's choice is kept
    finally:
        gc.enable()
