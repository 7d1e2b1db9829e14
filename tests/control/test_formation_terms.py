"""`formation_tick`, term by term: the observer step it takes for each kind of agent (engaged, held before the
start, isolated, pinned without neighbours), the reference it hands the position law (eq. 13, carried `lead_s`
ahead for link-delay compensation, order 2 and 3), and no feed-forward before the start. Each test fails when one
term of the composition is wrong (mutmut over gcs/control/formation.py: docs/testing.md)."""
import numpy as np
import pytest

from gcs.control.formation import FormationParams, formation_error, formation_tick
from gcs.control.observer import ObserverGains, observer_step
from gcs.control.position import ThrustLimits, limit_force, position_force
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains

MODEL = QuadrotorParams()
GAINS = ObserverGains(30, 20, 10)
POSITION = TsmcGains()
WIDE = ThrustLimits(max_tilt_rad=np.radians(80), max_thrust_fraction=1.0, min_thrust_fraction=0.0)
DT = 0.01
ENGAGED, PINNED_ALONE, ISOLATED, HELD = 0, 1, 2, 3  # the four agents of `swarm()`


def params(order: int, feedforward: bool = False, limits: ThrustLimits = WIDE) -> FormationParams:
    return FormationParams(MODEL, GAINS, POSITION, limits, 0.0, DT, order, feedforward)


def swarm(seed: int = 3) -> dict:
    """Four agents of two in-neighbours each: 0 engaged (pinned, both neighbours live), 1 pinned at b = 0.5 with no
    live neighbour, 2 neither pinned nor hearing anyone (isolated), 3 not engaged yet. Estimates near the states,
    so that no limit is reached."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(4, 3)) + [0.0, 0.0, 3.0]
    v = 0.3 * rng.normal(size=(4, 3))
    return dict(
        p=p, v=v, p_hat=p + 0.05 * rng.normal(size=(4, 3)), v_hat=v + 0.05 * rng.normal(size=(4, 3)),
        offset=rng.normal(size=(4, 3)), nbr_p_hat=rng.normal(size=(4, 2, 3)) + [0.0, 0.0, 3.0],
        nbr_v_hat=0.3 * rng.normal(size=(4, 2, 3)), nbr_offset=rng.normal(size=(4, 2, 3)),
        w_nbrs=np.array([[1.0, 0.5], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]]), b=np.array([1.0, 0.5, 0.0, 1.0]),
        p0=rng.normal(size=3) + [0.0, 0.0, 3.0], v0=0.3 * rng.normal(size=3),
        engaged=np.array([True, True, True, False]), a_hat=0.2 * rng.normal(size=(4, 3)),
        nbr_a_hat=0.2 * rng.normal(size=(4, 2, 3)), u0=0.2 * rng.normal(size=3))


def tick(x: dict, fp: FormationParams, lead_s: float = 0.0):
    return formation_tick(**x, params=fp, lead_s=lead_s)


def alone_step(x: dict, i: int, order: int, *, v_hat=None, a_hat=None):
    """Agent i's observer step (eq. 8, and its order-3 form) on its own inputs."""
    return observer_step(
        p_hat=x["p_hat"][i], v_hat=x["v_hat"][i] if v_hat is None else v_hat,
        a_hat=x["a_hat"][i] if a_hat is None else a_hat, offset=x["offset"][i], nbr_p_hat=x["nbr_p_hat"][i],
        nbr_v_hat=x["nbr_v_hat"][i], nbr_a_hat=x["nbr_a_hat"][i], nbr_offset=x["nbr_offset"][i],
        w_nbrs=x["w_nbrs"][i], b=x["b"][i], p0=x["p0"], v0=x["v0"], u0=x["u0"], gains=GAINS, dt=DT, order=order)


@pytest.mark.parametrize("order", [2, 3])
def test_each_kind_of_agent_takes_its_own_observer_step(order):
    x = swarm()
    p_next, v_next, a_next = tick(x, params(order))[:3]
    for i in (ENGAGED, PINNED_ALONE):  # eq. 8 as it stands (a pinned agent hears the leader, whatever its b)
        want = alone_step(x, i, order)
        for got, w in zip((p_next[i], v_next[i], a_next[i]), want):
            np.testing.assert_allclose(got, w, rtol=1e-13, atol=1e-13)
    assert np.linalg.norm(v_next[PINNED_ALONE] - x["v_hat"][PINNED_ALONE]) > 1e-3  # it moved toward the leader
    # isolated: its velocity (and acceleration) estimate is dropped before the step, so it holds its slot estimate
    zero = np.zeros(3)
    want = alone_step(x, ISOLATED, order, v_hat=zero, a_hat=zero)
    for got, w in zip((p_next[ISOLATED], v_next[ISOLATED], a_next[ISOLATED]), want):
        np.testing.assert_allclose(got, w, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(p_next[ISOLATED], x["p_hat"][ISOLATED], atol=1e-15)
    # not engaged: held at its own position, at rest
    np.testing.assert_array_equal(p_next[HELD], x["p"][HELD])
    np.testing.assert_array_equal(v_next[HELD], 0.0)
    np.testing.assert_array_equal(a_next[HELD], 0.0)
    if order == 2:
        np.testing.assert_array_equal(a_next, 0.0)
    else:
        assert np.all(np.linalg.norm(a_next[[ENGAGED, PINNED_ALONE]], axis=1) > 1e-3)


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("lead_s", [0.0, 0.06])
def test_the_reference_is_the_estimate_carried_lead_s_ahead(order, lead_s):
    """eq. 13's reference for the instant the setpoint acts: p_hat + L v_hat (+ L^2/2 a_hat) and v_hat (+ L a_hat)
    for order 3; the observer itself is not carried."""
    x = swarm()
    fp = params(order)
    p_next, v_next, a_next, sp = tick(x, fp, lead_s)
    i = ENGAGED
    p_ref, v_ref = x["p_hat"][i] + lead_s * x["v_hat"][i], x["v_hat"][i]
    if order == 3:
        p_ref = p_ref + 0.5 * lead_s**2 * x["a_hat"][i]
        v_ref = v_ref + lead_s * x["a_hat"][i]
    want = limit_force(position_force(x["p"][i], x["v"][i], p_ref, v_ref, MODEL, POSITION), MODEL, WIDE)
    np.testing.assert_allclose(sp.force_n[i], want, rtol=1e-12)
    at_now = tick(x, fp, 0.0)
    for got, now in zip((p_next, v_next, a_next), at_now[:3]):
        np.testing.assert_array_equal(got, now)
    if lead_s:
        assert np.linalg.norm(sp.force_n[i] - at_now[3].force_n[i]) > 1e-3  # the lead is felt


@pytest.mark.parametrize("order", [2, 3])
def test_no_feedforward_before_the_start(order):
    """Until engaged the agent hovers where it is, and an isolated agent holds its slot estimate: the same setpoint
    with and without feed-forward; an engaged agent's changes."""
    x = swarm()
    without = tick(x, params(order, feedforward=False))[3]
    with_ff = tick(x, params(order, feedforward=True))[3]
    np.testing.assert_array_equal(with_ff.force_n[HELD], without.force_n[HELD])
    np.testing.assert_array_equal(with_ff.force_n[ISOLATED], without.force_n[ISOLATED])  # it has no reference motion
    assert np.linalg.norm(with_ff.force_n[ENGAGED] - without.force_n[ENGAGED]) > 1e-3
    # held: the reference is its own position at rest
    want = limit_force(position_force(x["p"][HELD], x["v"][HELD], x["p"][HELD], np.zeros(3), MODEL, POSITION),
                       MODEL, WIDE)
    np.testing.assert_allclose(without.force_n[HELD], want, rtol=1e-12)


def test_formation_error_is_the_distance_from_the_slot_about_the_leader():
    """Def. 1 / eq. 7: ||p_i - f_i - p0||, over the last axis."""
    p = np.array([[4.0, 1.0, 3.0], [1.0, 1.0, 1.0]])
    f = np.array([[1.0, -3.0, 0.0], [1.0, 1.0, 1.0]])
    p0 = np.array([0.0, 0.0, 3.0])
    np.testing.assert_allclose(formation_error(p, f, p0), [5.0, 3.0], rtol=1e-15)  # (3, 4, 0) and (0, 0, -3)
    np.testing.assert_allclose(formation_error(p[None], f, p0), [[5.0, 3.0]], rtol=1e-15)  # (T, N, 3) -> (T, N)


def test_an_observer_order_other_than_2_or_3_is_refused_by_name():
    with pytest.raises(ValueError, match=r"^observer order must be one of \[2, 3\], got 4$"):
        params(4)
