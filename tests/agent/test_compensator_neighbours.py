"""Neighbour estimates carried to the receiver's tick by their age, with ahat, forward or (early ones) back."""
import numpy as np
import pytest

from gcs.agent.compensator import Compensator
from gcs.agent.neighbours import NeighbourInputs
from gcs.control.quadrotor import QuadrotorParams
from gcs.scenario.model import DelayCompensation

P, V, A = np.array([[1.0, 2.0, 3.0]]), np.array([[0.5, -0.2, 0.0]]), np.array([[0.0, -0.25, 0.1]])


def inputs(stamp: float) -> NeighbourInputs:
    return NeighbourInputs(P, V, A, np.zeros((1, 3)), np.ones(1), np.array([stamp]), 1)


@pytest.mark.parametrize("age", [0.03, -0.004, -0.01])
def test_an_estimate_is_carried_to_now_with_its_acceleration(age):
    comp = Compensator(DelayCompensation(bandwidth_rad_s=50.0), QuadrotorParams(), period_s=0.01)
    out = comp.neighbours(inputs(100.0 - age), 100.0)
    np.testing.assert_allclose(out.p_hat, P + V * age + 0.5 * A * age * age)
    np.testing.assert_allclose(out.v_hat, V + A * age)
    np.testing.assert_array_equal(out.a_hat, A)


def test_an_early_estimate_is_carried_back_by_at_most_one_period():
    comp = Compensator(DelayCompensation(bandwidth_rad_s=50.0), QuadrotorParams(), period_s=0.01)
    out = comp.neighbours(inputs(100.5), 100.0)  # half a second in the future: a clock problem, not a stamp
    np.testing.assert_allclose(out.p_hat, P - V * 0.01 + 0.5 * A * 1e-4)


def test_without_compensation_estimates_pass_unchanged():
    comp = Compensator(DelayCompensation(enabled=False, bandwidth_rad_s=50.0), QuadrotorParams(), period_s=0.01)
    out = comp.neighbours(inputs(99.9), 100.0)
    np.testing.assert_array_equal(out.p_hat, P)
