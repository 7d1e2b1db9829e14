"""The rate- and acceleration-limited attitude command filter, alone and through the inner loop."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.attitude import (
    DEFAULT_ACCEL_AUTHORITY,
    DEFAULT_MAX_RATE_RAD_S,
    CommandFilterParams,
    command_filter_step,
    command_filter_step_c,
)
from gcs.control.inner_loop import InnerLoopParams, initial_state, inner_step
from gcs.control.quadrotor import QuadrotorParams
from gcs.scenario.model import VehicleSpec

MODEL = QuadrotorParams()
SPEC = VehicleSpec()
DT_ATT = 2e-3  # 500 Hz


def _run_filter(params: CommandFilterParams, target: tuple[float, float, float], seconds: float) -> np.ndarray:
    x, xd = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    out = []
    for _ in range(round(seconds / DT_ATT)):
        x, xd, xdd = command_filter_step_c(x, xd, target, params, DT_ATT)
        out.append(x + xd + xdd)
    return np.array(out)  # (T, 9): x, x', x''


def test_accel_limit_is_derived_from_the_torque_authority() -> None:
    p = CommandFilterParams().for_model(MODEL)
    expected = [DEFAULT_ACCEL_AUTHORITY * t / i for t, i in zip(MODEL.max_torque_nm, MODEL.inertia_kgm2)]
    np.testing.assert_allclose(p.max_accel_rad_s2, expected)
    np.testing.assert_allclose(p.max_accel_rad_s2, [125.0, 125.0, 29.76], rtol=1e-3)
    assert p.max_rate_rad_s == DEFAULT_MAX_RATE_RAD_S
    explicit = CommandFilterParams(max_accel_rad_s2=(50.0, 50.0, 10.0))
    assert explicit.for_model(MODEL) is explicit


@pytest.mark.parametrize("bad", [
    dict(natural_freq_rad_s=0.0), dict(max_rate_rad_s=(1.0, 1.0)), dict(max_rate_rad_s=(1.0, -1.0, 1.0)),
    dict(max_accel_rad_s2=(1.0, 0.0, 1.0)), dict(max_accel_rad_s2=(1.0, math.nan, 1.0)), dict(accel_authority=0.0),
    dict(accel_authority=1.5),
])
def test_validation_names_the_field(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        CommandFilterParams(**bad)


def test_unresolved_accel_limit_is_refused() -> None:
    with pytest.raises(ValueError, match="max_accel_rad_s2"):
        command_filter_step_c((0.0,) * 3, (0.0,) * 3, (0.1,) * 3, CommandFilterParams(), DT_ATT)
    with pytest.raises(ValueError, match="max_accel_rad_s2"):
        InnerLoopParams(MODEL, SPEC.attitude_gains, CommandFilterParams(), 1e-3, 2)


def test_small_steps_are_the_critically_damped_filter() -> None:
    """Inside the limits the law is x'' = wn^2 (r - x) - 2 wn x' (eq. 23's eta_d'' feed-forward)."""
    p = CommandFilterParams().for_model(MODEL)
    wn, target = p.natural_freq_rad_s, (0.01, -0.01, 0.002)
    x, xd = np.zeros(3), np.zeros(3)
    got = _run_filter(p, target, 0.3)
    for k in range(len(got)):
        xdd = wn * wn * (np.array(target) - x) - 2.0 * wn * xd
        xd = xd + DT_ATT * xdd
        x = x + DT_ATT * xd
        # atol: late in the step x'' is a small difference of large terms
        np.testing.assert_allclose(got[k], np.concatenate([x, xd, xdd]), rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("target", [(math.radians(30), 0.0, 0.0), (0.0, math.radians(-45), 0.0),
                                    (0.0, 0.0, math.radians(90)), (0.0, 0.0, math.radians(179))])
def test_large_steps_respect_rate_and_accel_limits_and_arrive(target) -> None:
    p = CommandFilterParams().for_model(MODEL)
    out = _run_filter(p, target, 1.5)
    x, xd, xdd = out[:, :3], out[:, 3:6], out[:, 6:]
    assert np.all(np.abs(xd) <= np.array(p.max_rate_rad_s) + 1e-9)
    assert np.all(np.abs(xdd) <= np.array(p.max_accel_rad_s2) + 1e-9)
    np.testing.assert_allclose(x[-1], target, atol=1e-6)
    step = np.array(target)
    big = np.abs(step) > 0
    assert np.all((x[:, big] / step[big]) < 1.01)  # the reference itself does not overshoot


@pytest.mark.parametrize("axis, deg", [(0, 10), (0, 30), (0, -30), (1, 30), (2, 20), (2, 90), (2, -90)])
def test_large_attitude_steps_settle_without_overshoot(axis: int, deg: float) -> None:
    """Through the inner loop (filter, eq. 23 on the exact kinematics, eq. 1): the feed-forward is achievable,
    so the vehicle neither swings the wrong way nor overshoots by more than 10 %, and the torque stays unsaturated."""
    params = InnerLoopParams.from_rates(MODEL, SPEC.attitude_gains, SPEC.command_filter, 1000.0, 500.0)
    eta_sp = np.zeros(3)
    eta_sp[axis] = math.radians(deg)
    s = initial_state(np.array([0.0, 0.0, 100.0]))
    hover = np.float64(MODEL.mass_kg * MODEL.gravity_mps2)
    frac, torque = [], []
    for _ in range(1500):
        s = inner_step(s, eta_sp, hover, params)
        frac.append(s.body.eta[axis] / eta_sp[axis])
        torque.append(np.abs(s.torque) / MODEL.max_torque)
    frac = np.array(frac)
    assert frac.max() < 1.10 and frac.min() > -0.10, (frac.min(), frac.max())
    assert np.all(np.abs(frac[1000:] - 1.0) < 0.02)  # within 2 % from 1 s on
    assert np.max(torque) < 1.0
    others = [i for i in range(3) if i != axis]
    assert np.abs(s.body.eta[others]).max() < 1e-3


# Known values of one step, each axis with limits of its own (wn = 10: gain wn/2 = 5, the braking curve's edge
# a / 25), so that an axis that read another's rate or acceleration, or a wrong edge, gives other numbers.
AXES = CommandFilterParams(natural_freq_rad_s=10.0, max_rate_rad_s=(50.0, 60.0, 70.0),
                           max_accel_rad_s2=(20.0, 40.0, 10.0))


@pytest.mark.parametrize("step", [command_filter_step_c, command_filter_step])
def test_on_the_braking_curve_each_axis_uses_its_own_acceleration(step):
    """|e| beyond the edge a/gain^2: the rate command is sqrt(2 a (|e| - edge/2)) = 8, 12, 6 rad/s (a = 20, 40,
    10; edges 0.8, 1.6, 0.4 rad); from 0.5 rad/s below it, x'' = 4 gain 0.5 = 10, within every limit."""
    x, xd, xdd = step(_vec(step, 0.0, 0.0, 0.0), _vec(step, 7.5, 11.5, 5.5), _vec(step, 2.0, 2.6, 2.0), AXES, DT_ATT)
    np.testing.assert_allclose(np.ravel(xdd), [10.0, 10.0, 10.0], rtol=1e-12)
    np.testing.assert_allclose(np.ravel(xd), [7.52, 11.52, 5.52], rtol=1e-12)
    np.testing.assert_allclose(np.ravel(x), [DT_ATT * 7.52, DT_ATT * 11.52, DT_ATT * 5.52], rtol=1e-12)


@pytest.mark.parametrize("step", [command_filter_step_c, command_filter_step])
def test_each_axis_keeps_its_own_rate_and_acceleration_limits(step):
    rates = CommandFilterParams(natural_freq_rad_s=10.0, max_rate_rad_s=(3.0, 4.0, 5.0),
                                max_accel_rad_s2=(20.0, 40.0, 10.0))
    # the rate command capped at each axis's max rate, approached from 0.1 rad/s below: x'' = 4 gain 0.1 = 2
    _, _, xdd = step(_vec(step, 0.0, 0.0, 0.0), _vec(step, 2.9, 3.9, 4.9), _vec(step, 2.0, 2.0, 2.0), rates, DT_ATT)
    np.testing.assert_allclose(np.ravel(xdd), [2.0, 2.0, 2.0], rtol=1e-9)
    # from rest, far from the target: each axis accelerates at its own limit
    _, xd, xdd = step(_vec(step, 0.0, 0.0, 0.0), _vec(step, 0.0, 0.0, 0.0), _vec(step, 2.0, -2.0, 2.0), rates, DT_ATT)
    np.testing.assert_allclose(np.ravel(xdd), [20.0, -40.0, 10.0], rtol=1e-12)
    np.testing.assert_allclose(np.ravel(xd), [DT_ATT * 20.0, -DT_ATT * 40.0, DT_ATT * 10.0], rtol=1e-12)


def _vec(step, a: float, b: float, c: float):
    """The filter's input as the step function takes it: a tuple of floats, or an array for the array adapter."""
    return (a, b, c) if step is command_filter_step_c else np.array([a, b, c])


def test_the_parameter_checks_accept_the_edges_of_their_ranges_and_say_what_is_unset():
    """Any positive frequency, rate and acceleration (below 1 too) and an authority of exactly 1 are valid; a
    filter whose acceleration limits are not derived yet says how to derive them."""
    CommandFilterParams(natural_freq_rad_s=0.5, max_rate_rad_s=(0.5, 0.5, 0.5), max_accel_rad_s2=(0.5, 0.5, 0.5),
                        accel_authority=1.0)
    for bad in (dict(natural_freq_rad_s=0.0), dict(max_rate_rad_s=(1.0, 0.0, 1.0)), dict(accel_authority=1.01)):
        with pytest.raises(ValueError):
            CommandFilterParams(**bad)
    with pytest.raises(ValueError, match=r"^command filter max_accel_rad_s2 is unset: derive it with "
                                         r"CommandFilterParams\.for_model$"):
        command_filter_step_c((0.0,) * 3, (0.0,) * 3, (0.0,) * 3, CommandFilterParams(), DT_ATT)
