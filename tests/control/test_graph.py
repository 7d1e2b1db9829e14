import numpy as np
import pytest

from gcs.control.graph import cut_off_agents, laplacian, messaging_matrix, validate_topology

RING_W = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]], dtype=float)
RING_B = np.array([1, 0, 0, 0], dtype=float)


def test_laplacian_rows_sum_to_zero():
    np.testing.assert_allclose(laplacian(RING_W).sum(axis=1), 0.0)


def test_section_iv_ring_eigenvalues():
    # control-notes: eig(H) = 2.380, 1.219 +/- 0.914j, 0.181, all with positive real part
    eig = np.linalg.eigvals(messaging_matrix(RING_W, RING_B))
    np.testing.assert_allclose(sorted(eig.real), [0.181, 1.219, 1.219, 2.380], atol=2e-3)
    np.testing.assert_allclose(sorted(abs(eig.imag)), [0, 0, 0.914, 0.914], atol=2e-3)


def test_spanning_tree_matches_eigenvalues():
    rng = np.random.default_rng(3)
    for _ in range(200):
        w = (rng.random((5, 5)) < 0.3).astype(float)
        np.fill_diagonal(w, 0)
        b = (rng.random(5) < 0.3).astype(float)
        reachable = not cut_off_agents(w, b)
        stable = bool(np.all(np.linalg.eigvals(messaging_matrix(w, b)).real > 1e-9))
        assert reachable == stable


@pytest.mark.parametrize(
    "w, b, expect",
    [
        (RING_W, np.zeros(4), "agents [1, 2, 3, 4] cannot be reached"),
        (np.zeros((4, 4)), RING_B, "agents [2, 3, 4] cannot be reached"),
        (RING_W + np.eye(4), RING_B, "self-loops"),
        (-RING_W, RING_B, "non-negative"),
        (np.zeros((3, 3)), RING_B, "must be 4x4"),
    ],
)
def test_validate_topology_names_the_problem(w, b, expect):
    problems = validate_topology(w, b)
    assert any(expect in p for p in problems), problems


def test_information_flows_along_w_ij():
    # w_12 = 1: agent 1 receives agent 2. With only b_2, agent 1 is reached, agent 2 is the root.
    w = np.zeros((2, 2))
    w[0, 1] = 1
    assert cut_off_agents(w, np.array([0.0, 1.0])) == []
    assert cut_off_agents(w, np.array([1.0, 0.0])) == [1]
