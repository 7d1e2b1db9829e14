import numpy as np
import pytest

from gcs.control.observer import ObserverGains, disagreement, gain_bound, observer_step

RING_NBR = np.array([[1], [2], [3], [0]])
F = np.array([[4, 0, 0], [0, 4, 0], [-4, 0, 0], [0, -4, 0]], dtype=float)
B = np.array([1.0, 0, 0, 0])
ZERO = np.zeros((4, 3))


def run_ring(p_hat, v_hat, p0_fn, gains, t_end, dt=0.01):
    w = np.ones((4, 1))
    for k in range(int(round(t_end / dt))):
        p0, v0 = p0_fn(k * dt)
        p_hat, v_hat, _ = observer_step(
            p_hat=p_hat, v_hat=v_hat, a_hat=ZERO, offset=F, nbr_p_hat=p_hat[RING_NBR], nbr_v_hat=v_hat[RING_NBR],
            nbr_a_hat=ZERO[RING_NBR], nbr_offset=F[RING_NBR], w_nbrs=w, b=B, p0=p0, v0=v0, u0=np.zeros(3),
            gains=gains, dt=dt, order=2)
    return p_hat, v_hat


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_observer_converges_on_ring_from_arbitrary_estimates(seed):
    rng = np.random.default_rng(seed)
    p0 = np.array([0.0, 1.0, 3.0])
    p_hat, v_hat = rng.normal(0, 5, (4, 3)), rng.normal(0, 2, (4, 3))
    p_hat, v_hat = run_ring(p_hat, v_hat, lambda t: (p0, np.zeros(3)), ObserverGains(30, 30), 10.0)
    np.testing.assert_allclose(p_hat - F, np.tile(p0, (4, 1)), atol=1e-6)
    np.testing.assert_allclose(v_hat, 0.0, atol=1e-6)


def test_observer_tracks_circle_within_notes_bound():
    # control-notes: steady error ~ 0.25 [H^-2 1]_i / (k1 k2) on the circle, <= 1.1 cm with k = 30
    def leader(t):
        return np.array([np.sin(0.5 * t), np.cos(0.5 * t), 3.0]), np.array([0.5 * np.cos(0.5 * t), -0.5 * np.sin(0.5 * t), 0.0])

    t_end = 20.0
    p_hat, _ = run_ring(F + leader(0)[0], np.zeros((4, 3)), leader, ObserverGains(30, 30), t_end)
    err = np.linalg.norm(p_hat - F - leader(t_end)[0], axis=1)
    assert np.all(err < 0.012), err
    assert err[1] == err.max()  # agent 2 is farthest from the leader


def test_printed_sign_is_unstable_corrected_is_stable():
    # eq. 8 as printed has +b_i(...): an eigenvalue at +0.25 (control-notes); ours is -k1 (H x I)
    H = np.array([[2, -1, 0, 0], [0, 1, -1, 0], [0, 0, 1, -1], [-1, 0, 0, 1]], dtype=float)
    printed = -(H - np.diag(B)) + np.diag(B)
    assert np.max(np.linalg.eigvals(printed).real) > 0.2
    assert np.max(np.linalg.eigvals(-H).real) < 0


def test_absent_neighbour_with_zero_weight_is_ignored_even_if_nan():
    d = disagreement(np.ones(3), np.full((1, 3), np.nan), np.zeros(1), np.array(0.0), np.zeros(3))
    np.testing.assert_array_equal(d, 0.0)


def test_gains_must_be_positive():
    with pytest.raises(ValueError, match="k1"):
        ObserverGains(0, 1)


def test_an_unpinned_agent_ignores_the_leader_state_and_an_absent_neighbour_is_ignored_even_as_nan():
    """b_i = 0 and w_ij = 0 leave their terms out of eq. 8's bracket, whatever the leader's or that neighbour's
    values (a receiver that never heard the leader holds NaN there)."""
    nan3 = np.full(3, np.nan)
    got = disagreement(np.array([1.0, 2.0, 3.0]), np.array([[0.0, 0.0, 0.0], [np.nan] * 3]), np.array([2.0, 0.0]),
                       np.array(0.0), nan3)
    np.testing.assert_array_equal(got, [2.0, 4.0, 6.0])


def test_the_gain_bound_of_a_single_weakly_pinned_agent():
    """H = [b] = [0.5]: lam = 0.5, so k < 2 Re(lam) / (|lam|^2 dt) = 4 / dt."""
    assert gain_bound(np.array([[0.5]]), 0.01) == pytest.approx(400.0, rel=1e-12)
    # a ring pinned at one agent: every eigenvalue enters, the bound is the smallest
    h = np.array([[2.0, -1.0], [-1.0, 1.0]])
    lam = np.linalg.eigvalsh(h)
    assert gain_bound(h, 0.01) == pytest.approx(min(2 * lam / (lam**2 * 0.01)), rel=1e-12)
