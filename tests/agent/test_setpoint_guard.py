"""The last check before SET_ATTITUDE_TARGET: no non-finite or out-of-range setpoint ever leaves."""
import math

import numpy as np
import pytest

from gcs.agent.safety import HOLD_AFTER_S, SetpointGuard, attitude_quat
from gcs.control.frames import euler_to_quat

FALLBACK = (np.array([0.0, 0.0, 0.0]), 0.05)


@pytest.mark.parametrize("eta, thrust, ok", [
    ((0.1, -0.2, 1.0), 0.5, True),
    ((math.nan, 0.0, 0.0), 0.5, False),
    ((0.0, math.inf, 0.0), 0.5, False),
    ((0.0, 0.0, 0.0), math.nan, False),
    ((0.0, 0.0, 0.0), 1.2, False),
    ((0.0, 0.0, 0.0), -0.01, False),
    ((1e308, 0.0, 0.0), 0.5, False),  # finite, but no attitude eq. 19 produces
    ((0.0, 2.0, 0.0), 0.5, False),
])
def test_validity(eta, thrust, ok):
    assert (attitude_quat(np.array(eta), thrust) is not None) is ok


def test_a_bad_setpoint_is_replaced_by_the_last_good_one_and_persistence_is_timed():
    g = SetpointGuard(FALLBACK)
    eta, thr, q, bad = g.check(0.0, np.array([math.nan, 0, 0]), 0.5)
    np.testing.assert_array_equal(eta, FALLBACK[0])  # nothing good yet: the idle setpoint
    np.testing.assert_allclose(q, [1.0, 0.0, 0.0, 0.0])
    assert thr == FALLBACK[1] and bad == 0.0
    g.check(0.01, np.array([0.1, 0.0, 0.0]), 0.55)
    eta, thr, q, bad = g.check(0.02, np.array([0.0, np.inf, 0.0]), 0.5)
    assert eta[0] == 0.1 and thr == 0.55 and bad == 0.0
    np.testing.assert_allclose(q, euler_to_quat(np.array([0.1, 0.0, 0.0])))  # the quaternion of what is sent
    *_, bad = g.check(0.02 + HOLD_AFTER_S + 0.01, np.array([0.0, 0.0, 0.0]), 7.0)
    assert bad > HOLD_AFTER_S and g.refused == 3 and len(g.history) == 2


def test_a_good_setpoint_is_sent_as_its_own_unit_quaternion():
    eta = np.array([0.2, -0.3, 1.2])
    sent = SetpointGuard(FALLBACK).check(0.0, eta, 0.6)
    np.testing.assert_array_equal(sent.eta_d, eta)
    np.testing.assert_array_equal(sent.q, euler_to_quat(eta))
    assert sent.thrust == 0.6 and sent.bad_s == 0.0


def test_an_invalid_fallback_is_refused_at_once():
    with pytest.raises(ValueError, match="fallback"):
        SetpointGuard((np.array([math.nan, 0.0, 0.0]), 0.05))
