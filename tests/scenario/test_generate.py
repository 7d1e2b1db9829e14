"""Generated scenarios: slots on a shape, graphs by rule, the three topology forms, and the checks at load."""
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.scenario import ScenarioError, load_scenario
from gcs.scenario.generate import GenerateError, TopologyRule, closest_pair, edges, slots
from gcs.scenario.template import scenario_text

SQUARE4 = Path("configs/square4.yaml")


@pytest.mark.parametrize("shape", ["circle", "grid", "line"])
def test_neighbouring_slots_are_spacing_apart_and_centred(shape):
    f = slots(9, shape, 4.0)
    assert f.shape == (9, 3) and np.all(f[:, 2] == 0)
    d, _, _ = closest_pair(f)
    assert d == pytest.approx(4.0)
    np.testing.assert_allclose(f.mean(axis=0), 0.0, atol=1e-9)


def test_rules_build_the_expected_edges():
    ids = (1, 2, 3, 4)
    f = slots(4, "line", 1.0)
    assert edges(ids, TopologyRule("ring"), f) == [(1, 2, 1.0), (2, 3, 1.0), (3, 4, 1.0), (4, 1, 1.0)]
    bi = edges(ids, TopologyRule("bidirectional-ring"), f)
    assert len(bi) == 8 and (1, 4, 1.0) in bi and (4, 1, 1.0) in bi
    assert len(edges(ids, TopologyRule("complete"), f)) == 12
    # on a line, agent 1's two nearest are 2 and 3; agent 3's are 2 and 4
    kn = edges(ids, TopologyRule("k-nearest", 2), f)
    assert {j for i, j, _ in kn if i == 1} == {2, 3} and {j for i, j, _ in kn if i == 3} == {2, 4}


@pytest.mark.parametrize("text, message", [
    ("k-nearest:x", "K must be an integer >= 1"), ("ring:3", "takes no parameter"), ("star", "unknown topology"),
])
def test_bad_rules_say_what_is_wrong(text, message):
    with pytest.raises(GenerateError, match=message):
        TopologyRule.parse(text, (1,))


def test_pins_must_be_agents():
    with pytest.raises(GenerateError, match=r"pins \[7\]"):
        edges((1, 2, 3), TopologyRule("ring", pins=(7,)), slots(3, "line", 1.0))


@pytest.mark.parametrize("shape", ["lattice", "vertical line", "two coincide", "plane"])
def test_closest_pair_of_regular_shapes_matches_brute_force(shape):
    rng = np.random.default_rng(11)
    if shape == "lattice":
        pts = np.stack(np.meshgrid(*[np.arange(6.0)] * 3), -1).reshape(-1, 3) * 2.0 + rng.normal(0, 0.01, (216, 3))
    elif shape == "vertical line":  # every point on one x: a sweep along x alone would compare all pairs
        pts = np.column_stack([np.zeros(300), np.zeros(300), rng.permutation(300) * 1.5])
    elif shape == "two coincide":
        pts = rng.uniform(-9, 9, (50, 3))
        pts[37] = pts[4]
    else:
        pts = np.column_stack([rng.uniform(-30, 30, (400, 2)), np.full(400, 3.0)])
    d, i, j = closest_pair(pts)
    full = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    np.fill_diagonal(full, np.inf)
    assert i < j and d == pytest.approx(full.min()) and full[i, j] == pytest.approx(d)


@pytest.mark.parametrize("shape", ["random", "grid", "line", "clusters"])
def test_k_nearest_is_the_brute_force_order_ties_to_the_lower_index(shape):
    from gcs.scenario.generate import k_nearest
    rng = np.random.default_rng(5)
    if shape == "random":
        xy = rng.uniform(-40, 40, (500, 2))
    elif shape == "grid":  # many equal distances: the ties decide
        xy = np.stack(np.meshgrid(np.arange(15.0), np.arange(12.0)), -1).reshape(-1, 2) * 4.0
    elif shape == "line":
        xy = np.column_stack([np.arange(200.0) * 2.0, np.zeros(200)])
    else:
        xy = np.concatenate([rng.normal(c, 0.5, (60, 2)) for c in ((0, 0), (50, 50), (-80, 10))])
    for k in (1, 3, 6):
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        want = np.argsort(d, axis=1, kind="stable")[:, :k]
        np.testing.assert_array_equal(k_nearest(xy, k), want)


def test_closest_pair_over_blocks_matches_brute_force():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-50, 50, size=(700, 3))
    d, i, j = closest_pair(pts)
    full = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    np.fill_diagonal(full, np.inf)
    assert d == pytest.approx(full.min()) and full[i, j] == pytest.approx(d)


@pytest.mark.parametrize("rule", [TopologyRule("ring"), TopologyRule("bidirectional-ring", pins=(1, 9)),
                                  TopologyRule("k-nearest", 3), TopologyRule("complete")])
def test_generated_text_loads_as_written(tmp_path, rule):
    path = tmp_path / "gen.yaml"
    path.write_text(scenario_text("gen", 16, "circle", 4.0, rule, "scenario new"))
    s = load_scenario(path)
    assert s.n == 16 and s.ids == tuple(range(1, 17))
    np.testing.assert_allclose(s.topology.b[[i - 1 for i in rule.pins]], 1.0)
    assert s.topology.b.sum() == len(rule.pins)
    assert len(s.topology.edges()) == len(edges(s.ids, rule, s.offsets))


@pytest.mark.parametrize("n, hosted", [(4, None), (5, 5), (16, 16), (32, 32), (40, 20), (64, 32)])
def test_a_generated_swarm_beyond_four_agents_is_hosted_in_gcs_up(tmp_path, n, hosted):
    """One process per agent (the loader's default) is too many processes for a small machine: a generated
    scenario says how gcs up hosts its agents, in as few hosts of up to 32 as hold them, of equal size."""
    path = tmp_path / "gen.yaml"
    path.write_text(scenario_text("gen", n, "grid", 4.0, TopologyRule("bidirectional-ring", pins=(1,)), "scenario new"))
    sim = load_scenario(path).sim
    assert sim.agents_per_process == hosted and sim.vehicles_per_process is None and not sim.lockstep


def _square4(tmp_path: Path, topology) -> Path:
    raw = yaml.safe_load(SQUARE4.read_text())
    raw["topology"] = topology
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_edge_list_form_equals_the_dense_matrix(tmp_path):
    dense = load_scenario(SQUARE4).topology
    s = load_scenario(_square4(tmp_path, {"edges": [[1, 2], [2, 3], [3, 4], [4, 1, 1.0]], "pins": [1]}))
    np.testing.assert_array_equal(s.topology.w, dense.w)
    np.testing.assert_array_equal(s.topology.b, dense.b)


@pytest.mark.parametrize("topology, message", [
    ({"edges": [[1, 9, 1.0]], "pins": [1]}, r"topology\.edges.*entry 0"),
    ({"edges": [[1, 2, -1.0]], "pins": [1]}, r"weight > 0"),
    ({"edges": [[1, 2], [2, 3], [3, 4], [4, 1]], "pins": [5]}, r"topology\.pins.*unknown agent id"),
    ({"generate": "star"}, r"topology\.generate"),
    ({"generate": "k-nearest", "k": 0}, r"topology\.k"),
    ({"edges": [[1, 2], [2, 3], [3, 4], [4, 1]], "pins": [1], "colour": 3}, r"colour"),
])
def test_bad_topology_forms_name_the_key(tmp_path, topology, message):
    path = _square4(tmp_path, topology)
    with pytest.raises(ScenarioError, match=message) as err:
        load_scenario(path)
    assert str(path) in str(err.value)


def test_slots_closer_than_the_minimum_separation_are_refused(tmp_path):
    raw = yaml.safe_load(SQUARE4.read_text())
    raw["agents"][1]["offset_m"] = [3.5, 0.2, 0.0]
    path = tmp_path / "close.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError, match=r"agents 1 and 2 are 0\.54 m apart.*min_separation_m \(1 m\)"):
        load_scenario(path)


def test_observer_gains_unstable_on_the_graph_are_refused_at_load(tmp_path):
    raw = yaml.safe_load(SQUARE4.read_text())
    raw["control"]["observer"] = {"k1": 300.0, "k2": 300.0}
    path = tmp_path / "fast.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError, match="control.observer"):
        load_scenario(path)


def test_a_thousand_agents_load_quickly(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text(scenario_text("big", 1000, "grid", 4.0, TopologyRule("k-nearest", 3), "scenario new"))
    t0 = time.perf_counter()
    s = load_scenario(path)
    took = time.perf_counter() - t0
    assert s.n == 1000 and len(s.topology.edges()) == 3000
    print(f"1000 agents loaded in {took:.2f} s")  # a figure, not a timed assertion


@pytest.mark.integration  # starts a Python process
def test_cli_writes_a_scenario_that_loads(tmp_path):
    out = tmp_path / "ring12.yaml"
    res = subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", "12", "--topology",
                          "k-nearest:2", "--pins", "1,7", "-o", str(out)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "12 agents, 24 edges, pinned [1, 7]" in res.stdout
    assert load_scenario(out).n == 12
    bad = subprocess.run([sys.executable, "-m", "gcs", "scenario", "new", "--agents", "4", "--topology", "star",
                          "-o", str(tmp_path / "x.yaml")], capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "unknown topology 'star'" in bad.stderr and "Traceback" not in bad.stderr
