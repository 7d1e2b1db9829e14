"""Observer gains in topology documents: finite, and stable for eq. 8's forward-Euler step on the graph."""
import math
from pathlib import Path

import pytest

from gcs.scenario import load_scenario
from gcs.scenario.topology import TopologyDoc, TopologyError, apply_edit, build

SC = load_scenario(Path(__file__).resolve().parents[2] / "configs" / "square4.yaml")
DT = 1.0 / SC.control.rate_hz


def _build(gains):
    return build(apply_edit(TopologyDoc(1, SC.topology), {"observer_gains": gains}), SC.ids, version=2, force=False,
                 dt_s=DT, default_gains=SC.control.observer)


def test_moderate_gains_are_accepted():
    assert _build({"1": {"k1": 40.0, "k2": 20.0}}).observer_gains[1].k1 == 40.0


@pytest.mark.parametrize("k1", [math.inf, math.nan, -1.0, 0.0])
def test_non_finite_or_non_positive_gains_are_refused(k1):
    with pytest.raises(TopologyError, match="finite number > 0"):
        _build({"2": {"k1": k1, "k2": 30.0}})


def test_gains_beyond_the_euler_bound_are_refused_naming_the_bound():
    # square4's H has lambda_max ~ 2.38: k * 2.38 * 0.01 < 2 needs k < ~84
    with pytest.raises(TopologyError, match=r"k1 = 300 makes the observer diverge.*k < 84\.02"):
        _build({"1": {"k1": 300.0, "k2": 30.0}, "2": {"k1": 300.0, "k2": 30.0},
                "3": {"k1": 300.0, "k2": 30.0}, "4": {"k1": 300.0, "k2": 30.0}})
