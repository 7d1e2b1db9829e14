"""The vehicle's inner loop (eq. 1 physics + eqs. 20-23 attitude TSMC + command filter), as simvehicle runs it."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcs.control.attitude import CommandFilterParams
from gcs.control.inner_loop import InnerLoopParams, initial_state, inner_step
from gcs.control.quadrotor import QuadrotorParams
from gcs.scenario.model import VehicleSpec

SPEC = VehicleSpec()


def _params(model: QuadrotorParams, physics_hz: float = 1000.0, attitude_hz: float = 500.0) -> InnerLoopParams:
    return InnerLoopParams.from_rates(model, SPEC.attitude_gains, CommandFilterParams(), physics_hz, attitude_hz)


def _run(s, eta_sp, thrust_n, params, seconds, wind=None):
    for _ in range(round(seconds / params.physics_dt)):
        s = inner_step(s, np.asarray(eta_sp, float), np.float64(thrust_n), params, wind)
    return s


@pytest.mark.parametrize("hover_thrust", [0.3, 0.5, 0.7])
def test_hover_thrust_fraction_balances_weight(hover_thrust: float) -> None:
    model = QuadrotorParams(hover_thrust=hover_thrust)
    params = _params(model)
    s0 = initial_state(np.array([1.0, -2.0, 3.0]), yaw_rad=0.4)
    s = _run(s0, [0.0, 0.0, 0.4], hover_thrust * model.max_thrust_n, params, 2.0)  # normalised -> N, §4.4
    np.testing.assert_allclose(s.body.p, s0.body.p, atol=1e-9)
    np.testing.assert_allclose(s.body.v, 0.0, atol=1e-9)
    np.testing.assert_allclose(s.body.eta, [0.0, 0.0, 0.4], atol=1e-9)


@pytest.mark.parametrize("drag", [5.67e-4, 0.5, 2.0])
def test_free_fall_with_linear_drag_matches_closed_form(drag: float) -> None:
    model = QuadrotorParams(drag_ns_per_m=(drag, drag, drag))
    params = _params(model)
    z0, t = 50.0, 1.5
    s = _run(initial_state(np.array([0.0, 0.0, z0])), [0.0, 0.0, 0.0], 0.0, params, t)
    m, g = model.mass_kg, model.gravity_mps2
    tau = m / drag
    v_inf = -g * tau  # m v' = -m g - J v
    v = v_inf * (1.0 - np.exp(-t / tau))
    z = z0 + v_inf * (t - tau * (1.0 - np.exp(-t / tau)))
    np.testing.assert_allclose(s.body.v, [0.0, 0.0, v], rtol=2e-3, atol=1e-9)
    np.testing.assert_allclose(s.body.p, [0.0, 0.0, z], rtol=2e-3, atol=1e-9)


def test_ground_contact_never_sinks_and_stays_level() -> None:
    params = _params(QuadrotorParams())
    s = initial_state(np.array([0.0, 0.0, 0.5]))
    zs = []
    for _ in range(1500):
        s = inner_step(s, np.array([0.3, -0.2, 0.0]), np.float64(0.0), params)
        zs.append(s.body.p[2])
    assert min(zs) >= 0.0 and bool(s.on_ground)
    np.testing.assert_allclose(s.body.v, 0.0)
    np.testing.assert_allclose(s.body.eta[:2], 0.0)


def test_thrust_is_saturated_at_max() -> None:
    model = QuadrotorParams()
    params = _params(model)
    s = _run(initial_state(np.array([0.0, 0.0, 1.0])), [0.0, 0.0, 0.0], 10 * model.max_thrust_n, params, 0.1)
    a_max = model.max_thrust_n / model.mass_kg - model.gravity_mps2
    assert s.body.v[2] == pytest.approx(a_max * 0.1, rel=1e-2)


@pytest.mark.parametrize(
    "eta_sp",
    [[np.radians(10), 0, 0], [0, np.radians(-10), 0], [0, 0, np.radians(20)], [np.radians(10), np.radians(10), -0.3],
     [np.radians(30), 0, 0], [0, 0, np.radians(90)]],
)
def test_attitude_step_response_converges(eta_sp) -> None:
    model = QuadrotorParams()
    params = _params(model)
    s = initial_state(np.array([0.0, 0.0, 100.0]))
    hover = model.mass_kg * model.gravity_mps2
    err = []
    for _ in range(2500):
        s = inner_step(s, np.asarray(eta_sp, float), np.float64(hover), params)
        err.append(np.abs(s.body.eta - eta_sp).max())
    assert max(err[-500:]) < 1e-3  # settled by 2 s
    assert np.abs(s.body.omega).max() < 1e-2


@pytest.mark.parametrize("axis", [0, 1])
def test_small_roll_pitch_steps_do_not_overshoot(axis: int) -> None:
    model = QuadrotorParams()
    params = _params(model)
    eta_sp = np.zeros(3)
    eta_sp[axis] = np.radians(5)
    s = initial_state(np.array([0.0, 0.0, 100.0]))
    angles = []
    for _ in range(1000):
        s = inner_step(s, eta_sp, np.float64(model.mass_kg * model.gravity_mps2), params)
        angles.append(s.body.eta[axis])
    assert max(angles) < 1.05 * eta_sp[axis] and min(angles) > -1e-3
    assert abs(angles[500] - eta_sp[axis]) < 0.05 * eta_sp[axis]  # within 5 % at 0.5 s


def test_attitude_rate_choice_does_not_change_the_settled_attitude() -> None:
    model = QuadrotorParams()
    target = np.array([0.1, -0.1, 0.3])
    finals = []
    for physics_hz, attitude_hz in [(1000, 500), (2000, 1000), (1000, 250)]:
        params = _params(model, physics_hz, attitude_hz)
        s = _run(initial_state(np.array([0.0, 0.0, 100.0])), target, model.mass_kg * model.gravity_mps2, params, 1.5)
        finals.append(s.body.eta)
    np.testing.assert_allclose(finals, [target] * 3, atol=1e-3)


def test_wind_force_accelerates_the_vehicle() -> None:
    model = replace(QuadrotorParams(), drag_ns_per_m=(0.0, 0.0, 0.0))
    params = _params(model)
    s = _run(initial_state(np.array([0.0, 0.0, 10.0])), [0, 0, 0], model.mass_kg * model.gravity_mps2, params, 1.0,
             wind=np.array([0.5, 0.0, 0.0]))
    assert s.body.v[0] == pytest.approx(0.5 / model.mass_kg, rel=1e-2)
