"""The last check before SET_ATTITUDE_TARGET: no non-finite or out-of-range setpoint ever leaves."""
import math

import numpy as np
import pytest

from gcs.agent.guard import HOLD_AFTER_S, SetpointGuard, valid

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
    assert valid(np.array(eta), thrust) is ok


def test_a_bad_setpoint_is_replaced_by_the_last_good_one_and_persistence_is_timed():
    g = SetpointGuard(FALLBACK)
    eta, thr, bad = g.check(0.0, np.array([math.nan, 0, 0]), 0.5)
    np.testing.assert_array_equal(eta, FALLBACK[0])  # nothing good yet: the idle setpoint
    assert thr == FALLBACK[1] and bad == 0.0
    g.check(0.01, np.array([0.1, 0.0, 0.0]), 0.55)
    eta, thr, bad = g.check(0.02, np.array([0.0, np.inf, 0.0]), 0.5)
    assert eta[0] == 0.1 and thr == 0.55 and bad == 0.0
    *_, bad = g.check(0.02 + HOLD_AFTER_S + 0.01, np.array([0.0, 0.0, 0.0]), 7.0)
    assert bad > HOLD_AFTER_S and g.refused == 3 and len(g.history) == 2
