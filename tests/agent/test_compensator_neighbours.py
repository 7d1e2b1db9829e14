"""Neighbour estimates carried to the receiver's tick by their age, with ahat, forward or (early ones) back."""
import numpy as np
import pytest

from gcs.agent.compensator import Compensator
from gcs.agent.neighbours import ExtrapolationLimits, NeighbourInputs, extrapolate_estimates
from gcs.bus.messages import ESTIMATE_A, ESTIMATE_F, ESTIMATE_P, ESTIMATE_V
from gcs.control.quadrotor import QuadrotorParams
from gcs.scenario.model import DelayCompensation

P, V, A = np.array([[1.0, 2.0, 3.0]]), np.array([[0.5, -0.2, 0.0]]), np.array([[0.0, -0.25, 0.1]])
F = np.array([[4.0, 0.0, -1.0]])


class Carried:
    """One neighbour's row after the carry, by column."""

    def __init__(self, x: np.ndarray) -> None:
        self.p_hat, self.v_hat = x[:, ESTIMATE_P], x[:, ESTIMATE_V]
        self.a_hat, self.offset = x[:, ESTIMATE_A], x[:, ESTIMATE_F]


def carried_by(comp: Compensator, stamp: float, now_wall: float) -> Carried:
    nbr = NeighbourInputs.of(P, V, A, F, np.ones(1), np.array([stamp]), 1)
    c = comp.extrapolation
    return Carried(extrapolate_estimates(nbr.x, nbr.t, now_wall, c.back_s, c.covered_s))


def compensator(enabled: bool = True) -> Compensator:
    return Compensator(DelayCompensation(enabled=enabled, bandwidth_rad_s=50.0), QuadrotorParams(), period_s=0.01)


@pytest.mark.parametrize("age", [0.03, -0.004, -0.01])
def test_an_estimate_is_carried_to_now_with_its_acceleration(age):
    out = carried_by(compensator(), 100.0 - age, 100.0)
    np.testing.assert_allclose(out.p_hat, P + V * age + 0.5 * A * age * age)
    np.testing.assert_allclose(out.v_hat, V + A * age)
    np.testing.assert_array_equal(out.a_hat, A)
    np.testing.assert_array_equal(out.offset, F)


def test_an_early_estimate_is_carried_back_by_at_most_one_period():
    out = carried_by(compensator(), 100.5, 100.0)  # half a second in the future: a clock problem, not a stamp
    np.testing.assert_allclose(out.p_hat, P - V * 0.01 + 0.5 * A * 1e-4)


def test_an_old_estimate_is_carried_forward_by_at_most_the_covered_delay():
    comp = compensator()
    covered = comp.spec.covered_s
    out = carried_by(comp, 90.0, 100.0)  # ten seconds old
    np.testing.assert_allclose(out.p_hat, P + V * covered + 0.5 * A * covered * covered)


def test_without_compensation_estimates_pass_unchanged():
    comp = compensator(enabled=False)
    assert comp.extrapolation == ExtrapolationLimits()
    out = carried_by(comp, 99.9, 100.0)
    np.testing.assert_array_equal(out.p_hat, P)
    np.testing.assert_array_equal(out.v_hat, V)


def test_a_hosts_agents_are_carried_in_one_call_as_each_alone():
    rng = np.random.default_rng(5)
    x, t = rng.normal(0, 2, (4, 3, 12)), 100.0 - rng.uniform(-0.02, 0.2, (4, 3))
    now = 100.0 + rng.uniform(0, 0.002, 4)
    back, covered = np.array([0.01, 0.0, 0.01, 0.02]), np.array([0.06, 0.0, 0.1, 0.06])
    together = extrapolate_estimates(x, t, now[:, None], back[:, None], covered[:, None])
    for i in range(4):
        np.testing.assert_array_equal(together[i], extrapolate_estimates(x[i], t[i], now[i], back[i], covered[i]))
