"""One law, two number types: the float path (one vehicle, `math`) and the batched array path
(components of shape (N,), numpy) of every hot-path function give the same numbers, and the (..., 3)
adapters agree with both."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import pytest

from gcs.control.attitude import (
    CommandFilterParams,
    attitude_torque,
    attitude_torque_c,
    command_filter_step,
    command_filter_step_c,
)
from gcs.control.frames import (
    enu_to_ned,
    euler_enu_to_ned,
    euler_to_quat,
    flu_to_frd,
    quat_enu_flu_to_ned_frd,
    quat_to_euler,
)
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, initial_state, inner_step, inner_step_c
from gcs.control.numerics import ARRAY, SCALAR, ns
from gcs.control.quadrotor import (
    QuadrotorParams,
    RigidBodyComponents,
    RigidBodyState,
    body_acceleration_for,
    body_acceleration_for_c,
    cross_c,
    euler_rates,
    euler_rates_c,
    euler_trig,
    step,
    step_c,
    thrust_axis,
    thrust_axis_c,
)
from gcs.control.tsmc import TsmcGains, sat, surface, tsmc_command
from gcs.scenario.model import VehicleSpec

N = 64
RTOL = 1e-12
ATOL = 0.0
SEQUENCE_ATOL = 1e-12  # after 300 steps a last-bit difference of math vs numpy trig could grow near 0
MODEL = QuadrotorParams()
SPEC = VehicleSpec()
ATT_GAINS = SPEC.attitude_gains
FILTER = CommandFilterParams().for_model(MODEL)
INNER = InnerLoopParams.from_rates(MODEL, ATT_GAINS, CommandFilterParams(), 1000.0, 500.0)


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(seed)


def _v3(rng: np.random.Generator, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return tuple(rng.uniform(lo, hi, N) for _ in range(3))


def _eta(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return rng.uniform(-1.2, 1.2, N), rng.uniform(-1.2, 1.2, N), rng.uniform(-np.pi, np.pi, N)


def _body(rng: np.random.Generator) -> RigidBodyComponents:
    p = (rng.uniform(-10, 10, N), rng.uniform(-10, 10, N), rng.uniform(-0.02, 5.0, N))  # some on the ground
    return RigidBodyComponents(p, _v3(rng, -5, 5), _eta(rng), _v3(rng, -5, 5))


def _pick(x: Any, i: int) -> Any:
    """Agent i of a batched argument, as plain floats (bools stay bools); other leaves unchanged."""
    if isinstance(x, np.ndarray):
        return x[i].item()
    if isinstance(x, tuple):
        items = [_pick(v, i) for v in x]
        return type(x)(*items) if hasattr(x, "_fields") else tuple(items)
    return x


def _leaves(x: Any) -> list:
    if isinstance(x, tuple):
        return [leaf for v in x for leaf in _leaves(v)]
    return [x]


def _same_on_both_paths(fn: Callable[..., Any], *args: Any) -> None:
    """fn on the batch equals fn on each agent's floats; the float path really returns Python floats."""
    batch = _leaves(fn(*args))
    singles = [_leaves(fn(*_pick(args, i))) for i in range(N)]
    for k, leaf in enumerate(batch):
        per_agent = [s[k] for s in singles]
        assert all(isinstance(v, (float, bool, int)) and not isinstance(v, np.generic) for v in per_agent), \
            f"output {k}: float path returned {type(per_agent[0])}"
        if isinstance(leaf, np.ndarray) and leaf.shape == (N,):
            np.testing.assert_allclose(np.array(per_agent, dtype=float), leaf.astype(float), rtol=RTOL, atol=ATOL,
                                       err_msg=f"output {k}")
        else:  # a scalar shared by the batch, e.g. the tick
            assert all(v == leaf for v in per_agent), f"output {k}"


def test_namespace_follows_the_component_type() -> None:
    assert ns(1.0) is SCALAR and ns(np.float64(1.0)) is SCALAR and ns(np.zeros(3)) is ARRAY
    for name in ("clip", "where", "minimum", "maximum", "sqrt", "copysign", "abs"):
        assert hasattr(SCALAR, name) and hasattr(ARRAY, name)


@pytest.mark.parametrize("seed", [0, 1])
def test_a_batch_gives_the_per_axis_laws_numbers_exactly(seed: int) -> None:
    """The command filter and the attitude TSMC of a batch are the one-axis laws called axis by axis (eqs. 21-23
    written out here a second time, term by term), to the last bit."""
    from gcs.control.attitude import filter_axis
    from gcs.control.frames import wrap_angle

    rng = _rng(20 + seed)
    x, x_dot = _eta(rng), _v3(rng, -5, 5)
    target = tuple(xi + rng.choice([-1, 1], N) * rng.choice([1e-3, 0.05, 0.5, 3.0], N) for xi in x)
    dt, gain = 2e-3, 0.5 * FILTER.natural_freq_rad_s
    got = command_filter_step_c(x, x_dot, target, FILTER, dt)
    for k in range(3):
        accel = FILTER.max_accel_rad_s2[k]
        want = filter_axis(ARRAY, x[k], x_dot[k], target[k], gain, accel / (gain * gain),
                            FILTER.max_rate_rad_s[k], accel, dt)
        for out, w in zip(got, want):
            np.testing.assert_array_equal(out[k], w)
    eta, omega, eta_d, eta_d_dot, eta_d_ddot = _eta(rng), _v3(rng, -5, 5), _eta(rng), _v3(rng, -3, 3), _v3(rng, -100, 100)
    trig = euler_trig(eta)
    eta_dot = euler_rates_c(trig, omega)
    eta_ddot = tuple(eta_d_ddot[k] + tsmc_command(wrap_angle(eta[k] - eta_d[k]), eta_dot[k] - eta_d_dot[k], ATT_GAINS)
                     for k in range(3))
    ix, iy, iz = MODEL.inertia_kgm2
    ax, ay, az = body_acceleration_for_c(trig, eta_dot, eta_ddot)
    gx, gy, gz = cross_c(omega, (ix * omega[0], iy * omega[1], iz * omega[2]))
    for got_k, want_k in zip(attitude_torque_c(eta, omega, eta_d, eta_d_dot, eta_d_ddot, MODEL, ATT_GAINS),
                             (ix * ax + gx, iy * ay + gy, iz * az + gz)):
        np.testing.assert_array_equal(got_k, want_k)


@pytest.mark.parametrize("seed", [0, 1])
def test_kinematics(seed: int) -> None:
    rng = _rng(seed)
    eta, omega = _eta(rng), _v3(rng, -5, 5)
    _same_on_both_paths(euler_trig, eta)
    _same_on_both_paths(lambda e, w: euler_rates_c(euler_trig(e), w), eta, omega)
    _same_on_both_paths(lambda e, d, dd: body_acceleration_for_c(euler_trig(e), d, dd),
                        eta, _v3(rng, -5, 5), _v3(rng, -200, 200))
    _same_on_both_paths(lambda e: thrust_axis_c(euler_trig(e)), eta)
    _same_on_both_paths(cross_c, _v3(rng, -5, 5), _v3(rng, -5, 5))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("wind", [None, (0.5, -0.2, 0.1)])
def test_rigid_body_step_with_saturation_and_ground(seed: int, wind) -> None:
    rng = _rng(seed)
    thrust = rng.uniform(-5.0, 1.2 * MODEL.max_thrust_n, N)  # below 0 and above the maximum: clipped
    torque = _v3(rng, -2.0, 2.0)  # beyond max_torque_nm: clipped
    _same_on_both_paths(lambda b, t, q: step_c(b, t, q, MODEL, 1e-3, wind), _body(rng), thrust, torque)


@pytest.mark.parametrize("seed", [0, 1])
def test_tsmc_surface_command_and_sat(seed: int) -> None:
    rng = _rng(seed)
    e1, e2 = rng.uniform(-3, 3, N), rng.uniform(-3, 3, N)
    e1[:8] = rng.uniform(-1e-3, 1e-3, 8)  # inside the smoothing eps
    for gains in (TsmcGains(), ATT_GAINS):
        _same_on_both_paths(lambda a, b: surface(a, b, gains), e1, e2)
        _same_on_both_paths(lambda a, b: tsmc_command(a, b, gains), e1, e2)
    _same_on_both_paths(sat, rng.uniform(-3, 3, N))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_command_filter_in_every_regime(seed: int) -> None:
    rng = _rng(seed)
    x = _eta(rng)
    # targets near (linear), far (braking curve, rate limit), across the +-pi seam (wrap)
    target = tuple(xi + rng.choice([-1, 1], N) * rng.choice([1e-3, 0.05, 0.5, 3.0], N) for xi in x)
    x_dot = _v3(rng, -5, 5)
    _same_on_both_paths(lambda a, b, c: command_filter_step_c(a, b, c, FILTER, 2e-3), x, x_dot, target)


@pytest.mark.parametrize("seed", [0, 1])
def test_attitude_torque(seed: int) -> None:
    rng = _rng(seed)
    _same_on_both_paths(lambda *a: attitude_torque_c(*a, MODEL, ATT_GAINS),
                        _eta(rng), _v3(rng, -5, 5), _eta(rng), _v3(rng, -3, 3), _v3(rng, -100, 100))


def _inner_batch(rng: np.random.Generator, tick: int) -> InnerLoopComponents:
    return InnerLoopComponents(_body(rng), _eta(rng), _v3(rng, -3, 3), _v3(rng, -0.5, 0.5),
                               rng.uniform(0, 1, N) < 0.2, tick)


@pytest.mark.parametrize("tick", [0, 1])  # with and without the attitude update
def test_inner_step_one_call(tick: int) -> None:
    rng = _rng(10 + tick)
    _same_on_both_paths(lambda s, e, t: inner_step_c(s, e, t, INNER, None), _inner_batch(rng, tick), _eta(rng),
                        rng.uniform(0, MODEL.max_thrust_n, N))


def test_inner_step_closed_sequence_stays_identical() -> None:
    """300 steps (climb from the ground, attitude steps): the paths do not drift apart."""
    rng = _rng(3)
    p = np.column_stack([rng.uniform(-5, 5, N), rng.uniform(-5, 5, N), np.zeros(N)])
    batch = InnerLoopComponents.from_state(initial_state(p, rng.uniform(-np.pi, np.pi, N)))
    singles = [_pick(batch, i) for i in range(N)]
    eta_sp, thrust = _eta(rng), rng.uniform(0.55, 0.7, N) * MODEL.max_thrust_n
    wind = (0.3, 0.0, -0.1)
    for _ in range(300):
        batch = inner_step_c(batch, eta_sp, thrust, INNER, wind)
        singles = [inner_step_c(s, _pick(eta_sp, i), float(thrust[i]), INNER, wind) for i, s in enumerate(singles)]
    for k, leaf in enumerate(_leaves(batch)[:-1]):  # all but the tick
        np.testing.assert_allclose([_leaves(s)[k] for s in singles], leaf, rtol=RTOL, atol=SEQUENCE_ATOL,
                                   err_msg=f"leaf {k}")


def test_array_adapters_agree_with_the_component_laws() -> None:
    rng = _rng(5)
    eta, omega = np.column_stack(_eta(rng)), np.column_stack(_v3(rng, -5, 5))
    for i in (0, 1):  # a single (3,) vector runs on floats, the (N, 3) batch on arrays
        np.testing.assert_allclose(euler_rates(eta[i], omega[i]), euler_rates(eta, omega)[i], rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(thrust_axis(eta[i]), thrust_axis(eta)[i], rtol=RTOL, atol=ATOL)
        np.testing.assert_allclose(body_acceleration_for(eta[i], omega[i], omega[i] * 10),
                                   body_acceleration_for(eta, omega, omega * 10)[i], rtol=RTOL, atol=ATOL)
    eta_d, rates = np.column_stack(_eta(rng)), np.column_stack(_v3(rng, -3, 3))
    np.testing.assert_allclose(attitude_torque(eta[2], omega[2], eta_d[2], rates[2], rates[2], MODEL, ATT_GAINS),
                               attitude_torque(eta, omega, eta_d, rates, rates, MODEL, ATT_GAINS)[2],
                               rtol=RTOL, atol=ATOL)
    x, xd, r = command_filter_step(eta, omega, eta_d, FILTER, 2e-3)
    x3, xd3, r3 = command_filter_step(eta[3], omega[3], eta_d[3], FILTER, 2e-3)
    np.testing.assert_allclose(np.concatenate([x3, xd3, r3]), np.concatenate([x[3], xd[3], r[3]]), rtol=RTOL, atol=ATOL)

    p = np.column_stack([rng.uniform(-5, 5, N), rng.uniform(-5, 5, N), rng.uniform(0.5, 5, N)])
    body = RigidBodyState(p, omega, eta, omega)
    thrust, torque = rng.uniform(0, 30, N), np.column_stack(_v3(rng, -1, 1))
    batch, ground = step(body, thrust, torque, MODEL, 1e-3)
    one, ground_one = step(RigidBodyState(p[4], omega[4], eta[4], omega[4]), np.float64(thrust[4]), torque[4],
                           MODEL, 1e-3)
    for a, b in zip((one.p, one.v, one.eta, one.omega), (batch.p[4], batch.v[4], batch.eta[4], batch.omega[4])):
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=ATOL)
    assert ground_one.shape == () and ground.shape == (N,)

    s_batch = initial_state(p, 0.3)
    s_one = initial_state(p[6], 0.3)
    for _ in range(4):
        s_batch = inner_step(s_batch, eta_d, thrust, INNER)
        s_one = inner_step(s_one, eta_d[6], np.float64(thrust[6]), INNER)
    np.testing.assert_allclose(s_one.body.p, s_batch.body.p[6], rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(s_one.torque, s_batch.torque[6], rtol=RTOL, atol=ATOL)
    assert s_one.tick == s_batch.tick == 4


@pytest.mark.parametrize("fn, width", [(enu_to_ned, 3), (flu_to_frd, 3), (euler_enu_to_ned, 3), (euler_to_quat, 3),
                                       (quat_enu_flu_to_ned_frd, 4), (quat_to_euler, 4)])
def test_frame_conversions_of_one_vector_match_the_batch(fn, width: int) -> None:
    rng = _rng(width)
    x = np.column_stack(_eta(rng)) if width == 3 else euler_to_quat(np.column_stack(_eta(rng)))
    batch = fn(x)
    for i in range(0, N, 7):
        np.testing.assert_allclose(fn(x[i]), batch[i], rtol=RTOL, atol=ATOL)
    assert fn(x[0]).shape == batch[0].shape
