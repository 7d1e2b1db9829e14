from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from gcs.scenario import load_scenario
from gcs.sim.engine import SimResult, simulate

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
DURATION_S = 2.0
LOSSY = ("links.mavlink.delay_ms=20", "links.mavlink.jitter_ms=5", "links.mavlink.loss=0.2",
         "links.zenoh.delay_ms=5", "links.zenoh.loss=0.2", "links.seed=7")


def assert_same(a: SimResult, b: SimResult) -> None:
    for f in fields(SimResult):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, dict):
            assert x == y, f.name
        else:
            np.testing.assert_array_equal(x, y, err_msg=f.name)


@pytest.mark.parametrize("overrides", [(), LOSSY], ids=["ideal", "delay+jitter+loss"])
def test_same_scenario_and_seed_give_identical_arrays(overrides):
    sc = load_scenario(CONFIG, overrides)
    assert_same(simulate(sc, DURATION_S), simulate(sc, DURATION_S))


def test_the_seed_is_what_changes_a_lossy_run():
    a = simulate(load_scenario(CONFIG, LOSSY), DURATION_S)
    b = simulate(load_scenario(CONFIG, (*LOSSY[:-1], "links.seed=8")), DURATION_S)
    assert not np.array_equal(a.p_hat, b.p_hat)
    assert a.link_stats["1/up"]["lost"] > 0 and a.link_stats["1/up"]["sent"] == 200


def test_a_delayed_link_shows_in_the_state_age():
    r = simulate(load_scenario(CONFIG, ("links.mavlink.delay_ms=30",)), DURATION_S)
    age_ms = (r.t[:, None] - r.t_state)[50:] * 1e3
    np.testing.assert_allclose(age_ms, 30.0, atol=1e-6)  # 30 ms down, samples at the tick boundaries


def test_blackouts_are_refused_with_their_key():
    from gcs.scenario.model import ScenarioError

    sc = load_scenario(CONFIG, ("links.agents.2.mavlink.blackouts=[{at_s: 1, for_s: 1}]",))
    with pytest.raises(ScenarioError, match="blackouts.*gcs up"):
        simulate(sc, DURATION_S)
