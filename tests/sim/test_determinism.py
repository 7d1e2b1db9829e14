from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from gcs.scenario import load_scenario
from gcs.sim.engine import LinkModel, SimResult, simulate

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
DURATION_S = 2.0
LOSSY = LinkModel(delay_s=0.02, loss=0.2, seed=7)


def assert_same(a: SimResult, b: SimResult) -> None:
    for f in fields(SimResult):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(CONFIG)


@pytest.mark.parametrize("link", [LinkModel(), LOSSY], ids=["ideal", "delay+loss"])
def test_same_scenario_and_seed_give_identical_arrays(scenario, link):
    assert_same(simulate(scenario, DURATION_S, link), simulate(scenario, DURATION_S, link))


def test_the_seed_is_what_changes_a_lossy_run(scenario):
    a = simulate(scenario, DURATION_S, LOSSY)
    b = simulate(scenario, DURATION_S, LinkModel(LOSSY.delay_s, LOSSY.loss, LOSSY.seed + 1))
    assert not np.array_equal(a.p_hat, b.p_hat)
