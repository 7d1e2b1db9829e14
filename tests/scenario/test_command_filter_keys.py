"""vehicle.command_filter_max_rate_rad_s / command_filter_max_accel_rad_s2: optional, strict, per agent."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from gcs.control.attitude import DEFAULT_MAX_RATE_RAD_S
from gcs.control.inner_loop import InnerLoopParams
from gcs.scenario import ScenarioError, load_scenario

SQUARE4 = Path("configs/square4.yaml")


def test_absent_keys_give_px4_rates_and_an_accel_limit_from_the_model() -> None:
    spec = load_scenario(SQUARE4).agents[0].vehicle
    assert spec.command_filter.max_rate_rad_s == DEFAULT_MAX_RATE_RAD_S
    assert spec.command_filter.max_accel_rad_s2 is None  # derived per vehicle model by the inner loop
    params = InnerLoopParams.from_rates(spec.model, spec.attitude_gains, spec.command_filter, 1000.0, 500.0)
    assert params.command_filter.max_accel_rad_s2 == pytest.approx((125.0, 125.0, 0.5 * 0.5 / 8.4e-3))


def test_keys_set_the_limits_and_agents_may_override(tmp_path: Path) -> None:
    raw = yaml.safe_load(SQUARE4.read_text())
    raw["vehicle"]["command_filter_max_rate_rad_s"] = [3.0, 3.0, 2.0]
    raw["vehicle"]["command_filter_max_accel_rad_s2"] = [100, 100, 20]
    raw["agents"][2]["vehicle"] = {"command_filter_max_accel_rad_s2": [50.0, 50.0, 10.0]}
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(raw))
    s = load_scenario(path)
    assert s.agents[0].vehicle.command_filter.max_rate_rad_s == (3.0, 3.0, 2.0)
    assert s.agents[0].vehicle.command_filter.max_accel_rad_s2 == (100.0, 100.0, 20.0)
    assert s.agents[2].vehicle.command_filter.max_rate_rad_s == (3.0, 3.0, 2.0)
    assert s.agents[2].vehicle.command_filter.max_accel_rad_s2 == (50.0, 50.0, 10.0)


@pytest.mark.parametrize("key", ["command_filter_max_rate_rad_s", "command_filter_max_accel_rad_s2"])
@pytest.mark.parametrize("value, expected", [
    ("[1, 2]", "expected a list of 3 finite numbers"),
    ("[1, -2, 3]", "expected 3 numbers > 0"),
    ("[0, 1, 1]", "expected 3 numbers > 0"),
    ("[1, .nan, 1]", "expected a list of 3 finite numbers"),
    ("fast", "expected a list of 3 finite numbers"),
    ("null", "expected a list of 3 finite numbers"),
    ("[true, 1, 1]", "expected a list of 3 finite numbers"),
])
def test_bad_values_name_file_key_and_expectation(key: str, value: str, expected: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario(SQUARE4, [f"vehicle.{key}={value}"])
    msg = str(err.value)
    assert str(SQUARE4) in msg and f"vehicle.{key}" in msg and expected in msg, msg
