"""PX4's position cascade (gcs.control.velocity_cascade): every term with its sign and its own gain, the limits,
the NaN-axis rules of `trajectory_setpoint`, and convergence on a double integrator."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.position import ThrustLimits
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.velocity_cascade import (
    CascadeGains,
    CascadeLimits,
    CascadeState,
    TrajectorySetpoint,
    acceleration_setpoint,
    cascade_force,
    thrust_vector,
    velocity_setpoint,
)

# distinct values, so that a swapped pair of gains changes the numbers
GAINS = CascadeGains(xy_pos_p=0.9, z_pos_p=1.3, xy_vel_p=2.1, z_vel_p=4.7, xy_vel_i=0.3, z_vel_i=1.9,
                     xy_vel_d=0.25, z_vel_d=0.05)
WIDE = CascadeLimits(xy_vel_max_mps=100.0, z_vel_up_mps=100.0, z_vel_down_mps=100.0, xy_acc_max_mps2=100.0)
NAN = math.nan


def sp(position=(NAN, NAN, NAN), velocity=(NAN, NAN, NAN), acceleration=(NAN, NAN, NAN)) -> TrajectorySetpoint:
    return TrajectorySetpoint(position_m=np.array(position, float), velocity_mps=np.array(velocity, float),
                              acceleration_mps2=np.array(acceleration, float))


def test_velocity_setpoint_is_the_feed_forward_plus_each_axis_own_gain_times_the_error() -> None:
    v = velocity_setpoint(np.array([1.0, 2.0, 3.0]), sp((2.0, 0.0, 4.0), (0.5, 0.0, -0.25)), GAINS, WIDE)
    np.testing.assert_allclose(v, [0.5 + 0.9 * 1.0, 0.9 * -2.0, -0.25 + 1.3 * 1.0])


def test_axes_without_a_position_take_the_feed_forward_and_axes_with_neither_stay_free() -> None:
    v = velocity_setpoint(np.array([1.0, 2.0, 3.0]), sp((NAN, 5.0, NAN), (0.7, NAN, NAN)), GAINS, WIDE)
    assert v[0] == pytest.approx(0.7) and v[1] == pytest.approx(0.9 * 3.0) and math.isnan(v[2])


def test_the_horizontal_speed_and_the_climb_and_descent_rates_are_limited() -> None:
    lim = CascadeLimits(xy_vel_max_mps=2.0, z_vel_up_mps=3.0, z_vel_down_mps=1.5)
    up = velocity_setpoint(np.zeros(3), sp((30.0, 40.0, 100.0)), GAINS, lim)
    np.testing.assert_allclose(up, [1.2, 1.6, 3.0])  # the direction kept, the norm cut to 2
    down = velocity_setpoint(np.zeros(3), sp(velocity=(0.0, 0.0, -9.0)), GAINS, lim)
    assert down[2] == pytest.approx(-1.5)


def test_acceleration_is_p_on_the_velocity_error_plus_the_feed_forward() -> None:
    v_sp = np.array([1.0, -2.0, 0.5])
    a, state = acceleration_setpoint(np.zeros(3), v_sp, sp(acceleration=(0.1, NAN, -0.2)), CascadeState(), GAINS,
                                     WIDE, 0.01)
    np.testing.assert_allclose(a, [0.1 + 2.1 * 1.0, 2.1 * -2.0, -0.2 + 4.7 * 0.5])
    np.testing.assert_allclose(state.velocity_integral, [0.3 * 1.0 * 0.01, 0.3 * -2.0 * 0.01, 1.9 * 0.5 * 0.01])


def test_the_integral_acts_with_its_sign_and_the_d_term_opposes_the_measured_acceleration() -> None:
    held = CascadeState(velocity_integral=np.array([0.2, -0.1, 0.4]), previous_velocity=np.zeros(3))
    a, _ = acceleration_setpoint(np.zeros(3), np.zeros(3), sp(), held, GAINS, WIDE, 0.01)
    np.testing.assert_allclose(a, [0.2, -0.1, 0.4])  # zero error: the integral alone
    speeding = CascadeState(previous_velocity=np.zeros(3))
    v = np.array([0.01, 0.0, 0.01])  # 1 m/s^2 in x and z over 10 ms, measured through the 5 Hz low-pass
    a, st = acceleration_setpoint(v, v, sp(), speeding, GAINS, WIDE, 0.01)
    blend = 1 - math.exp(-2 * math.pi * 5.0 * 0.01)
    np.testing.assert_allclose(st.acceleration, [blend, 0.0, blend])
    np.testing.assert_allclose(a, [-0.25 * blend, 0.0, -0.05 * blend])


def test_uncontrolled_axes_get_only_their_feed_forward_and_no_integral() -> None:
    state = CascadeState(velocity_integral=np.array([0.5, 0.5, 0.5]))
    a, after = acceleration_setpoint(np.array([3.0, 3.0, 3.0]), np.array([NAN, 1.0, NAN]),
                                     sp(acceleration=(0.4, NAN, NAN)), state, GAINS, WIDE, 0.01)
    assert a[0] == pytest.approx(0.4) and a[2] == 0.0
    assert after.velocity_integral[0] == 0.0 and after.velocity_integral[2] == 0.0


def test_horizontal_acceleration_is_limited_and_the_integral_frozen_meanwhile() -> None:
    lim = CascadeLimits(xy_acc_max_mps2=2.0)
    a, state = acceleration_setpoint(np.zeros(3), np.array([30.0, 40.0, 0.0]), sp(), CascadeState(), GAINS, lim, 0.01)
    assert math.hypot(a[0], a[1]) == pytest.approx(2.0) and a[0] / a[1] == pytest.approx(0.75)
    np.testing.assert_allclose(state.velocity_integral[:2], 0.0)  # saturated toward the error: no wind-up
    wound = CascadeState(velocity_integral=np.array([5.0, 5.0, 0.0]))  # saturating by itself, the error negative
    _, unwinding = acceleration_setpoint(np.array([1.0, 1.0, 0.0]), np.array([0.5, 0.5, 0.0]), sp(), wound, GAINS,
                                         lim, 0.01)
    assert (unwinding.velocity_integral[:2] < 5.0).all()  # growth that eases the saturation is not frozen


def test_thrust_vector_gives_the_acceleration_on_eq_2() -> None:
    model = QuadrotorParams(mass_kg=1.5, drag_ns_per_m=(0.1, 0.2, 0.3))
    v = np.array([1.0, -1.0, 0.5])
    u = thrust_vector(np.array([0.5, -0.25, 1.0]), v, model, ThrustLimits(max_tilt_rad=math.radians(60)))
    np.testing.assert_allclose(u, np.array([0.1, -0.2, 0.15]) + 1.5 * np.array([0.5, -0.25, 9.8 + 1.0]))


def test_the_cascade_brings_a_double_integrator_to_the_point_without_steady_error() -> None:
    model, limits = QuadrotorParams(), ThrustLimits(max_tilt_rad=math.radians(45))
    p, v, state, dt = np.zeros(3), np.zeros(3), CascadeState(), 0.01
    target = sp((4.0, -3.0, 2.0))
    for _ in range(2000):
        u, state = cascade_force(p=p, v=v, setpoint=target, state=state, gains=CascadeGains(), limits=CascadeLimits(),
                                 model=model, thrust_limits=limits, dt=dt)
        acc = (u - model.drag * v) / model.mass_kg - np.array([0.0, 0.0, model.gravity_mps2])
        v = v + acc * dt
        p = p + v * dt
    np.testing.assert_allclose(p, [4.0, -3.0, 2.0], atol=0.01)  # the horizontal integral's slow tail
    np.testing.assert_allclose(v, 0.0, atol=0.01)


@pytest.mark.parametrize("field", ["xy_pos_p", "z_vel_i", "xy_vel_d"])
def test_gains_must_be_finite_and_not_negative(field: str) -> None:
    with pytest.raises(ValueError, match=field):
        CascadeGains(**{field: -0.1})
