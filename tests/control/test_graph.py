import numpy as np
import pytest

from gcs.control.graph import Graph, GraphProblem, ProblemKind, laplacian, messaging_matrix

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
        reachable = not Graph(w, b).cut_off()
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
def test_graph_problems_name_the_problem(w, b, expect):
    problems = Graph(w, b, (1, 2, 3, 4)).problems()
    assert any(expect in str(p) for p in problems), problems


def test_problems_are_structured_with_the_agents_concerned():
    assert Graph(RING_W, np.zeros(4)).problems() == [GraphProblem(ProblemKind.NO_SPANNING_TREE, (1, 2, 3, 4))]
    [loop] = Graph(RING_W + np.diag([0, 0, 1, 0]), RING_B).problems()
    assert loop.kind is ProblemKind.SELF_LOOP and loop.agents == (3,)
    w = RING_W.copy()
    w[1, 2] = -1.0
    [neg] = Graph(w, RING_B).problems()
    assert neg.kind is ProblemKind.NEGATIVE_WEIGHT and neg.agents == (2,)
    assert Graph(RING_W, RING_B).problems() == []


def test_ids_are_the_public_names_of_rows():
    g = Graph(RING_W, RING_B, (11, 12, 13, 14))  # a real fleet's system ids
    assert g.in_neighbours(11) == {12: 1.0} and g.in_neighbours(14) == {11: 1.0}
    assert g.pin(11) == 1.0 and g.pin(12) == 0.0
    assert Graph(RING_W, np.zeros(4), (11, 12, 13, 14)).cut_off() == [11, 12, 13, 14]
    assert g.cut_off(alive=[11, 12, 13]) == [12, 13]  # information flows 11 -> 14 -> 13 -> 12: 14 is dead
    idx, w = g.neighbour_table()
    assert idx.tolist() == [[1], [2], [3], [0]] and w.tolist() == [[1.0]] * 4
    assert Graph.from_edges((11, 12, 13, 14), [(11, 12, 1.0), (12, 13, 1.0), (13, 14, 1.0), (14, 11, 1.0)],
                            {11: 1.0}).w.tolist() == RING_W.tolist()


def test_information_flows_along_w_ij():
    # w_12 = 1: agent 1 receives agent 2. With only b_2, agent 1 is reached, agent 2 is the root.
    w = np.zeros((2, 2))
    w[0, 1] = 1
    assert Graph(w, np.array([0.0, 1.0])).cut_off() == []
    assert Graph(w, np.array([1.0, 0.0])).cut_off() == [2]
