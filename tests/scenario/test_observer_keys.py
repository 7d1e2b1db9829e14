"""control.observer.{order, k3} and control.position_gains.feedforward: defaults, values, and errors that name
the file, the key and what was expected."""
from pathlib import Path

import pytest

from gcs.scenario import ScenarioError, load_scenario
from gcs.scenario.topology import TopologyDoc, TopologyError

ROOT = Path(__file__).resolve().parents[2]
SQUARE4 = ROOT / "configs" / "square4.yaml"
RING16 = ROOT / "configs" / "ring16.yaml"


def test_square4_keeps_the_paper_observer_and_no_feedforward():
    c = load_scenario(SQUARE4).control
    assert c.observer_order == 2 and c.feedforward is False
    assert (c.observer.k1, c.observer.k2) == (30.0, 30.0)


def test_overrides_set_order_k3_and_feedforward():
    c = load_scenario(SQUARE4, ["control.observer.order=3", "control.observer.k3=45",
                                "control.position_gains.feedforward=true"]).control
    assert (c.observer_order, c.observer.k3, c.feedforward) == (3, 45.0, True)
    assert c.position_gains.k1 == 5.0  # the TSMC gains beside the switch are read as before


def test_ring16_is_a_one_way_ring_of_sixteen_with_one_pinned_agent_and_slots_2m_apart():
    import numpy as np

    s = load_scenario(RING16)
    assert s.n == 16 and s.topology.b.tolist() == [1.0] + [0.0] * 15
    for i, a in enumerate(s.ids):
        assert s.topology.in_neighbours(a) == {s.ids[(i + 1) % 16]: 1.0}  # agent i hears agent i + 1
    f = s.offsets
    gaps = np.linalg.norm(f[:, None] - f[None], axis=-1) + np.eye(16) * 1e9
    assert gaps.min() >= 2.0
    assert s.control.observer_order == 3 and s.control.feedforward


@pytest.mark.parametrize("override, key, expected", [
    ("control.observer.order=4", "control.observer.order", "expected one of 2, 3, got 4"),
    ("control.observer.order=two", "control.observer.order", "expected one of 2, 3, got 'two'"),
    ("control.observer.order=true", "control.observer.order", "expected one of 2, 3, got True"),
    ("control.observer.k3=0", "control.observer.k3", "expected a number > 0"),
    ("control.observer.k3=.nan", "control.observer.k3", "expected a finite number"),
    ("control.observer.k4=1", "control.observer", "unknown key(s) ['k4']"),
    ("control.position_gains.feedforward=yes please", "control.position_gains.feedforward", "expected true or false"),
    ("control.position_gains.feedfoward=true", "control.position_gains", "unknown key(s) ['feedfoward']"),
    ("control.observer.k1=90", "control.observer", "k1 = 90 makes the observer diverge at the 100 Hz control rate"),
    ("control.rate_hz=50", "control.observer", "k < 42.01"),  # the control notes' "k > ~42 at 50 Hz"
])
def test_bad_observer_keys_name_file_key_and_expectation(override, key, expected):
    overrides = [override, "control.observer.k2=45"] if override.startswith("control.rate_hz") else [override]
    with pytest.raises(ScenarioError) as err:
        load_scenario(SQUARE4, overrides)
    msg = str(err.value)
    assert str(SQUARE4) in msg and f"{key}:" in msg and expected in msg, msg


def test_k3_matters_only_to_order_3():
    load_scenario(SQUARE4, ["control.observer.k3=90"])  # above the bound, but order 2 never uses it
    with pytest.raises(ScenarioError, match="k3 = 90"):
        load_scenario(SQUARE4, ["control.observer.k3=90", "control.observer.order=3"])


def test_a_scheduled_topology_is_checked_against_the_bound_too(tmp_path):
    import yaml

    raw = yaml.safe_load(SQUARE4.read_text())
    raw["control"]["observer"] = {"k1": 70, "k2": 70}
    raw["topology_schedule"] = [{"at_s": 5, "B": [2, 0, 0, 0]}]  # lam_max 3.3: 70 is now above 2 / (lam dt)
    path = tmp_path / "sched.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError, match=r"topology_schedule\[0\]: k1 = 70 makes the observer diverge"):
        load_scenario(path)


def test_runtime_topology_documents_carry_k3():
    import json

    s = load_scenario(SQUARE4)
    d = {**TopologyDoc(1, s.topology).as_dict(), "version": 2, "observer_gains": {"2": {"k1": 20, "k2": 20, "k3": 25}}}
    doc = TopologyDoc.from_json(json.dumps(d), s.ids)
    assert doc.observer_gains[2].k3 == 25.0
    assert TopologyDoc.from_json(doc.to_json(), s.ids).observer_gains[2].k3 == 25.0
    d["observer_gains"] = {"2": {"k3": -1}}
    with pytest.raises(TopologyError, match="observer_gains.2: observer gain k3 must be a finite number > 0"):
        TopologyDoc.from_json(json.dumps(d), s.ids)
