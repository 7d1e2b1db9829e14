"""The order-3 observer against closed forms: the error dynamics and their steady states (docs/control.md, "The control
laws"), the gain condition and its forward-Euler bound, and feed-forward in the position law."""
import numpy as np
import pytest

from gcs.control.formation import FormationParams, formation_tick
from gcs.control.graph import Graph, messaging_matrix
from gcs.control.observer import ObserverGains, gain_bound, observer_rates, observer_step
from gcs.control.position import ThrustLimits, position_force
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains
from gcs.scenario.topology import TopologyError, check_stable


def one_way_ring(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Agent i hears agent i + 1 (the last hears the first), only the first hears the leader (Sec. IV for n = 4)."""
    w = np.zeros((n, n))
    w[np.arange(n), (np.arange(n) + 1) % n] = 1.0
    b = np.zeros(n)
    b[0] = 1.0
    return w, b, ((np.arange(n) + 1) % n)[:, None]


def run(n, leader, gains, order, t_end, dt=0.01, start_off=0.0):
    """The observer alone on a one-way ring, leader(t) -> (p0, v0, u0), started `start_off` m away from the
    leader's position (Sec. IV's slots, so that the offsets cancel too); returns the estimates at t_end."""
    w, b, nbr = one_way_ring(n)
    f = 4.0 * np.array([[np.cos(a), np.sin(a), 0.0] for a in 2 * np.pi * np.arange(n) / n])
    wk = np.ones((n, 1))
    p0, v0, u0 = leader(0.0)
    p, v, a = f + p0 + start_off, np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(int(round(t_end / dt))):
        p0, v0, u0 = leader(k * dt)
        p, v, a = observer_step(
            p_hat=p, v_hat=v, a_hat=a, offset=f, nbr_p_hat=p[nbr], nbr_v_hat=v[nbr], nbr_a_hat=a[nbr],
            nbr_offset=f[nbr], w_nbrs=wk, b=b, p0=p0, v0=v0, u0=u0, gains=gains, dt=dt, order=order)
    return p - f, v, a, messaging_matrix(w, b)


def polynomial(c, vel, acc, jerk):
    """p0 = c + vel t + acc t^2 / 2 + jerk t^3 / 6, and its derivatives."""
    return lambda t: (c + vel * t + 0.5 * acc * t * t + jerk * t ** 3 / 6, vel + acc * t + 0.5 * jerk * t * t,
                      acc + jerk * t)


C, V, U, J = np.array([1.0, -2.0, 3.0]), np.array([0.5, 0.2, 0.0]), np.array([0.3, -0.2, 0.1]), np.array([0.05, 0.02, -0.04])
K = ObserverGains(30.0, 30.0, 30.0)
DT = 0.01


@pytest.mark.parametrize("n", [4, 16])
def test_order3_tracks_a_constant_acceleration_leader_with_zero_error(n):
    t_end = 40.0
    xi, v, a, _ = run(n, polynomial(C, V, U, 0 * J), ObserverGains(60, 60, 60) if n == 16 else K, 3, t_end)
    p0, v0, u0 = polynomial(C, V, U, 0 * J)(t_end)
    np.testing.assert_allclose(xi, np.tile(p0, (n, 1)), atol=1e-7)
    np.testing.assert_allclose(v, np.tile(v0, (n, 1)), atol=1e-9)
    np.testing.assert_allclose(a, np.tile(u0, (n, 1)), atol=1e-9)


def test_order2_lags_a_constant_acceleration_leader_by_the_derived_amount():
    """zv -> -H^-1 1 u0 / k2; zp -> -(H^-2 1 / (k1 k2) + dt / (2 k1) H^-1 1) u0 in discrete time, whose dt -> 0
    limit is eq. 12's steady state -H^-2 1 u0 / (k1 k2)."""
    t_end = 30.0
    xi, v, _, h = run(4, polynomial(C, V, U, 0 * J), K, 2, t_end)
    p0, v0, _ = polynomial(C, V, U, 0 * J)(t_end)
    hi = np.linalg.inv(h)
    one = np.ones(4)
    zv = -np.outer(hi @ one, U) / K.k2
    zp = -np.outer(hi @ hi @ one, U) / (K.k1 * K.k2) - np.outer(hi @ one, U) * DT / (2 * K.k1)
    np.testing.assert_allclose(v - v0, zv, atol=1e-9)
    np.testing.assert_allclose(xi - p0, zp, atol=1e-9)
    continuous = -np.outer(hi @ hi @ one, U) / (K.k1 * K.k2)
    np.testing.assert_allclose(xi - p0, continuous, rtol=0.05)  # within O(dt k lam)
    np.testing.assert_allclose(hi @ hi @ one, [22, 40, 33, 27], rtol=0.05)  # the control notes' H^-2 1


def test_order3_lag_behind_a_constant_jerk_leader_is_h_cubed_over_k1_k2_k3():
    t_end = 30.0
    xi, _, _, h = run(4, polynomial(C, V, U, J), K, 3, t_end)
    p0 = polynomial(C, V, U, J)(t_end)[0]
    hi = np.linalg.inv(h)
    one = np.ones(4)
    za = -np.outer(hi @ one, J) / K.k3  # the exact discrete steady state, derived like eq. 12's
    zv = hi @ (za - 0.5 * DT * np.outer(one, J)) / K.k2
    zp = hi @ (zv + 0.5 * DT * za - DT * DT / 6 * np.outer(one, J)) / K.k1
    np.testing.assert_allclose(xi - p0, zp, atol=1e-9)
    continuous = -np.outer(hi @ hi @ hi @ one, J) / (K.k1 * K.k2 * K.k3)
    np.testing.assert_allclose(xi - p0, continuous, rtol=0.1)


def circle(r=1.0, omega=0.5):
    def leader(t):
        s, c = np.sin(omega * t), np.cos(omega * t)
        return (np.array([r * s, r * c, 3.0]), np.array([r * omega * c, -r * omega * s, 0.0]),
                np.array([-r * omega ** 2 * s, -r * omega ** 2 * c, 0.0]))
    return leader


@pytest.mark.parametrize("order, k", [(2, 30.0), (3, 30.0), (3, 60.0)])
def test_circle_on_sixteen_hops_matches_the_frequency_response(order, k):
    """On the leader's circle the error is the error system's response at s = j omega:
    |zp_i| = r omega^order |[(j omega + k H)^-order 1]_i| (the ring16 figures of docs/control.md)."""
    r, omega = 1.0, 0.5
    xi, _, _, h = run(16, circle(r, omega), ObserverGains(k, k, k), order, 60.0)
    err = np.linalg.norm(xi - circle(r, omega)(60.0)[0], axis=1)
    g = np.ones(16, dtype=complex)
    for _ in range(order):
        g = np.linalg.solve(1j * omega * np.eye(16) + k * h, g)
    predicted = r * omega ** order * np.abs(g)
    np.testing.assert_allclose(err, predicted, rtol=0.03)
    assert np.argmax(err) == 1  # agent 2, 16 hops from the leader
    quasi_static = r * omega ** order * np.linalg.matrix_power(np.linalg.inv(h), order) @ np.ones(16) / k ** order
    assert predicted.max() <= quasi_static.max()  # the first-order bound holds on this ring


def test_error_dynamics_are_block_triangular_with_eigenvalues_minus_k_lambda():
    w, b, _ = one_way_ring(4)
    h = messaging_matrix(w, b)
    k1, k2, k3 = 20.0, 30.0, 45.0
    z = np.zeros((4, 4))
    a = np.block([[-k1 * h, np.eye(4), z], [z, -k2 * h, np.eye(4)], [z, z, -k3 * h]])
    lam = np.linalg.eigvals(h)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(a)),
                               np.sort_complex(np.concatenate([-k1 * lam, -k2 * lam, -k3 * lam])), atol=1e-9)
    # the rates the code computes are exactly this matrix applied to the errors (u0' = 0)
    rng = np.random.default_rng(3)
    zp, zv, za = rng.normal(size=(3, 4, 3))
    p0, v0, u0 = rng.normal(size=(3, 3))
    nbr = ((np.arange(4) + 1) % 4)[:, None]
    rates = observer_rates(
        p_hat=zp + p0, v_hat=zv + v0, a_hat=za + u0, offset=np.zeros((4, 3)), nbr_p_hat=(zp + p0)[nbr],
        nbr_v_hat=(zv + v0)[nbr], nbr_a_hat=(za + u0)[nbr], nbr_offset=np.zeros((4, 1, 3)), w_nbrs=np.ones((4, 1)),
        b=b, p0=p0, v0=v0, u0=u0, gains=ObserverGains(k1, k2, k3), order=3)
    want = a @ np.concatenate([zp, zv, za])
    np.testing.assert_allclose(rates.p_dot - v0, want[:4], atol=1e-12)  # d/dt (phat - p0) = phat' - v0
    np.testing.assert_allclose(rates.v_dot - u0, want[4:8], atol=1e-12)
    np.testing.assert_allclose(rates.a_dot, want[8:], atol=1e-12)


@pytest.mark.parametrize("order", [2, 3])
def test_forward_euler_bound_is_tight(order):
    """Sec. IV ring at 100 Hz: lam_max = 2.380 sets k < 2 / (lam_max dt) = 84.0."""
    w, b, _ = one_way_ring(4)
    h = messaging_matrix(w, b)
    bound = gain_bound(h, DT)
    assert bound == pytest.approx(2 / (2.3803 * DT), rel=1e-4)
    hold = lambda t: (np.array([0.0, 1.0, 3.0]), np.zeros(3), np.zeros(3))  # noqa: E731
    for scale, grows in ((0.97, False), (1.03, True)):
        g = ObserverGains(*(3 * [scale * bound]))
        xi, _, _, _ = run(4, hold, g, order, 20.0, start_off=0.5)
        err = np.abs(xi - hold(0)[0]).max()
        assert (err > 1.0) == grows and (grows or err < 1e-6), (scale, err)
        graph = Graph(w, b, (1, 2, 3, 4))
        if grows:
            with pytest.raises(TopologyError, match="k1 = .* makes the observer diverge"):
                check_stable(graph, {}, g, DT, order)
        else:
            check_stable(graph, {}, g, DT, order)


def test_gain_bound_counts_complex_eigenvalues():
    h = np.array([[1.0, -2.0], [2.0, 1.0]])  # lam = 1 +/- 2j: 2 Re / |lam|^2 = 0.4
    assert gain_bound(h, 1.0) == pytest.approx(0.4)


def test_k3_is_checked_only_by_the_order_that_uses_it():
    w, b, _ = one_way_ring(4)
    graph = Graph(w, b, (1, 2, 3, 4))
    g = ObserverGains(30.0, 30.0, 90.0)  # k3 above the ring's bound of 84.0 at 100 Hz
    check_stable(graph, {}, g, DT, 2)
    with pytest.raises(TopologyError, match=r"k3 = 90 makes the observer diverge.*k < 84\.0"):
        check_stable(graph, {}, g, DT, 3)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_k3_must_be_finite_and_positive(bad):
    with pytest.raises(ValueError, match="k3"):
        ObserverGains(30.0, 30.0, bad)


MODEL = QuadrotorParams()
GAINS = TsmcGains()


def test_feedforward_adds_m_times_the_reference_acceleration():
    rng = np.random.default_rng(0)
    p, v, pr, vr, a = rng.normal(size=(5, 3))
    np.testing.assert_allclose(position_force(p, v, pr, vr, MODEL, GAINS, a) - position_force(p, v, pr, vr, MODEL, GAINS),
                               MODEL.mass_kg * a, atol=1e-12)


def params(order, feedforward, limits=ThrustLimits()):
    return FormationParams(MODEL, ObserverGains(30, 30, 30), GAINS, limits, 0.0, 0.01, order, feedforward)


def inputs(n, seed=1):
    rng = np.random.default_rng(seed)
    return dict(
        p=rng.normal(size=(n, 3)) + [0, 0, 3], v=rng.normal(size=(n, 3)) * 0.3, p_hat=rng.normal(size=(n, 3)) + [0, 0, 3],
        v_hat=rng.normal(size=(n, 3)) * 0.3, offset=rng.normal(size=(n, 3)), nbr_p_hat=rng.normal(size=(n, 2, 3)),
        nbr_v_hat=rng.normal(size=(n, 2, 3)), nbr_offset=rng.normal(size=(n, 2, 3)),
        w_nbrs=np.tile([1.0, 0.5], (n, 1)), b=np.array([1.0, 0.0, 0.0, 2.0][:n]), p0=rng.normal(size=(n, 3)),
        v0=rng.normal(size=(n, 3)), engaged=np.array([True, True, False, True][:n]), lead_s=np.full(n, 0.02),
        a_hat=rng.normal(size=(n, 3)) * 0.2, nbr_a_hat=rng.normal(size=(n, 2, 3)) * 0.2, u0=rng.normal(size=(n, 3)) * 0.2)


def tick(x, fp):
    return formation_tick(
        p=x["p"], v=x["v"], p_hat=x["p_hat"], v_hat=x["v_hat"], offset=x["offset"], nbr_p_hat=x["nbr_p_hat"],
        nbr_v_hat=x["nbr_v_hat"], nbr_offset=x["nbr_offset"], w_nbrs=x["w_nbrs"], b=x["b"], p0=x["p0"], v0=x["v0"],
        engaged=x["engaged"], params=fp, lead_s=x["lead_s"], a_hat=x["a_hat"], nbr_a_hat=x["nbr_a_hat"],
        u0=x["u0"])


@pytest.mark.parametrize("order, feedforward", [(2, False), (2, True), (3, False), (3, True)])
def test_one_agent_and_a_batch_give_the_same_tick(order, feedforward):
    """The agent calls formation_tick on (3,) vectors, the simulator on (N, 3) arrays: the same numbers."""
    x = inputs(4)
    fp = params(order, feedforward)
    p_b, v_b, a_b, sp_b = tick(x, fp)
    for i in range(4):
        p_i, v_i, a_i, sp_i = tick({k: val[i] for k, val in x.items()}, fp)
        for got, want in ((p_i, p_b[i]), (v_i, v_b[i]), (a_i, a_b[i]), (sp_i.eta_d, sp_b.eta_d[i]),
                          (sp_i.force_n, sp_b.force_n[i]), (sp_i.thrust, sp_b.thrust[i])):
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)
    if order == 2:
        np.testing.assert_array_equal(a_b, 0.0)
    np.testing.assert_array_equal(a_b[2], 0.0)  # not engaged: held at zero


def test_feedforward_is_vhat_dot_for_order_2_and_ahat_for_order_3_within_the_same_limits():
    x = inputs(4)
    x["engaged"] = np.ones(4, dtype=bool)
    x["nbr_v_hat"] = x["v_hat"][:, None] + 0.01 * x["nbr_v_hat"]  # small disagreements: no limit is reached
    x["v0"] = x["v_hat"] + 0.01 * x["v0"]
    x["p"], x["v"] = x["p_hat"] + 0.01 * x["p"], x["v_hat"] + 0.01 * x["v"]
    wide = ThrustLimits(max_tilt_rad=np.radians(80), max_thrust_fraction=1.0, min_thrust_fraction=0.0)
    for order in (2, 3):
        _, _, _, off = tick(x, params(order, False, wide))
        _, _, _, on = tick(x, params(order, True, wide))
        if order == 2:
            want = observer_rates(
                p_hat=x["p_hat"], v_hat=x["v_hat"], a_hat=x["a_hat"], offset=x["offset"], nbr_p_hat=x["nbr_p_hat"],
                nbr_v_hat=x["nbr_v_hat"], nbr_a_hat=x["nbr_a_hat"], nbr_offset=x["nbr_offset"], w_nbrs=x["w_nbrs"],
                b=x["b"], p0=x["p0"], v0=x["v0"], u0=x["u0"], gains=ObserverGains(30, 30, 30), order=2).v_dot
        else:
            want = x["a_hat"]
        np.testing.assert_allclose(on.force_n - off.force_n, MODEL.mass_kg * want, atol=1e-9)
    x["a_hat"] = np.tile([200.0, 0.0, 0.0], (4, 1))  # far beyond the tilt cone: limited like any command
    _, _, _, sp = tick(x, params(3, True))
    tilt = np.arctan2(np.linalg.norm(sp.force_n[:, :2], axis=1), sp.force_n[:, 2])
    assert np.all(tilt <= ThrustLimits().max_tilt_rad + 1e-9)
