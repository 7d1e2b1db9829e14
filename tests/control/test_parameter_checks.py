"""The laws' parameter checks at the edges of their ranges: the last valid value is taken, the first invalid one is
refused with a message that names the parameter and the value (eqs. 13-15 and 20-23: TsmcGains; the tilt cone and
thrust range of eq. 19: ThrustLimits; eq. 8: ObserverGains)."""
import math

import pytest

from gcs.control.observer import ObserverGains
from gcs.control.position import ThrustLimits
from gcs.control.tsmc import TsmcGains


@pytest.mark.parametrize("valid", [
    dict(alpha=1e-9), dict(beta=1e-9), dict(beta=1 - 1e-9), dict(k1=1e-9), dict(k2=0.0), dict(eps=1e-9),
])
def test_tsmc_gains_take_every_value_inside_their_ranges(valid):
    TsmcGains(**valid)


@pytest.mark.parametrize("invalid, message", [
    (dict(alpha=0.0), "tsmc alpha must be > 0, got 0.0"),
    (dict(beta=0.0), "tsmc beta must be in (0, 1), got 0.0"),
    (dict(beta=1.0), "tsmc beta must be in (0, 1), got 1.0"),
    (dict(k1=0.0), "tsmc gains need k1 > 0 and k2 >= 0, got k1=0.0, k2="),
    (dict(k2=-1e-9), "tsmc gains need k1 > 0 and k2 >= 0, got k1="),
    (dict(eps=0.0), "tsmc eps must be > 0, got 0.0"),
])
def test_tsmc_gains_refuse_the_first_value_outside_and_name_it(invalid, message):
    with pytest.raises(ValueError) as refused:
        TsmcGains(**invalid)
    assert str(refused.value).startswith(message)


@pytest.mark.parametrize("valid", [
    dict(max_tilt_rad=1e-9), dict(max_tilt_rad=math.pi / 2 - 1e-9), dict(min_thrust_fraction=0.0),
    dict(min_thrust_fraction=0.0, max_thrust_fraction=1.0), dict(min_thrust_fraction=0.5, max_thrust_fraction=0.5 + 1e-9),
])
def test_thrust_limits_take_every_value_inside_their_ranges(valid):
    ThrustLimits(**valid)


@pytest.mark.parametrize("invalid, message", [
    (dict(max_tilt_rad=0.0), "max_tilt must be in (0, 90) deg, got 0.0"),
    (dict(max_tilt_rad=math.pi / 2), "max_tilt must be in (0, 90) deg, got 90.0"),
    (dict(min_thrust_fraction=-1e-9), "thrust fractions need 0 <= min < max <= 1"),
    (dict(min_thrust_fraction=0.5, max_thrust_fraction=0.5), "thrust fractions need 0 <= min < max <= 1"),
    (dict(max_thrust_fraction=1.0 + 1e-9), "thrust fractions need 0 <= min < max <= 1"),
])
def test_thrust_limits_refuse_the_first_value_outside_and_name_it(invalid, message):
    with pytest.raises(ValueError) as refused:
        ThrustLimits(**invalid)
    assert str(refused.value) == message


def test_observer_gains_take_any_positive_gain():
    ObserverGains(1e-9, 1e-9, 1e-9)


@pytest.mark.parametrize("name, bad", [("k1", 0.0), ("k2", -1.0), ("k3", math.inf), ("k1", math.nan), ("k2", "30")])
def test_observer_gains_refuse_what_is_not_a_finite_positive_number(name, bad):
    with pytest.raises(ValueError) as refused:
        ObserverGains(**{name: bad})
    assert str(refused.value) == f"observer gain {name} must be a finite number > 0, got {bad}"
