"""The communication graph (Sec. 2.1), modelled once: W[i, j] > 0 means agent i receives agent j.

L = D - W with D = diag(row sums), B = diag(b_i), H = L + B. `Graph` speaks agent ids at every public
method (the MAVLink system ids of the vehicles, 1..N by default); rows are in `ids` order, and only
`neighbour_table` (for batch code) hands out row indices.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Iterable, Mapping

import numpy as np


def laplacian(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    return np.diag(w.sum(axis=1)) - w


def messaging_matrix(w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """H = L + B (Sec. 2.1)."""
    return laplacian(w) + np.diag(np.asarray(b, dtype=float))


def unreached_rows(w: np.ndarray, b: np.ndarray) -> list[int]:
    """Rows (0-based) the leader cannot reach: information flows j -> i along w_ij > 0 and enters at
    every b_i > 0. Empty iff Assumption 1 holds (a spanning tree rooted at the leader; all eig(H) Re > 0)."""
    rows, cols = np.nonzero(np.asarray(w) > 0)
    return _unreached(len(b), rows, cols, np.asarray(b) > 0)


def _unreached(n: int, rows: np.ndarray, cols: np.ndarray, pinned: np.ndarray) -> list[int]:
    """The BFS of `unreached_rows` over edges (receiver rows, sender cols) with a positive weight: O(N + E)."""
    order = np.argsort(cols, kind="stable")
    senders, receivers = cols[order], rows[order]
    start = np.searchsorted(senders, np.arange(n + 1))  # receivers[start[j]:start[j + 1]] hear j
    reached = np.asarray(pinned, dtype=bool).copy()
    queue = deque(np.nonzero(reached)[0].tolist())
    receivers_list, start_list = receivers.tolist(), start.tolist()
    while queue:
        j = queue.popleft()
        for i in receivers_list[start_list[j]:start_list[j + 1]]:
            if not reached[i]:
                reached[i] = True
                queue.append(i)
    return np.nonzero(~reached)[0].tolist()


class ProblemKind(Enum):
    SHAPE = "shape"
    NOT_FINITE = "not finite"
    NEGATIVE_WEIGHT = "negative weight"
    SELF_LOOP = "self-loop"
    UNKNOWN_ID = "unknown id"
    NO_SPANNING_TREE = "no spanning tree"


@dataclass(frozen=True)
class GraphProblem:
    """One reason a graph cannot be flown; `agents` are the ids concerned."""

    kind: ProblemKind
    agents: tuple[int, ...] = ()
    detail: str = ""

    def __str__(self) -> str:
        ids = list(self.agents)
        if self.kind is ProblemKind.NO_SPANNING_TREE:
            return f"no spanning tree from the leader (Assumption 1): agents {ids} cannot be reached from the leader"
        if self.kind is ProblemKind.SELF_LOOP:
            return f"self-loops are not allowed (agents {ids})"
        if self.kind is ProblemKind.NEGATIVE_WEIGHT:
            return f"weights must be non-negative (agents {ids})"
        if self.kind is ProblemKind.NOT_FINITE:
            return f"weights must be finite numbers (agents {ids})"
        if self.kind is ProblemKind.UNKNOWN_ID:
            return f"unknown agent id(s) {ids}{': ' + self.detail if self.detail else ''}"
        return self.detail


class Graph:
    """W (N x N) and B (N,), rows in `ids` order. Construct with `Graph(w, b, ids)` / `Graph.of` from a dense W, or
    `Graph.from_edges`. Held as its edges (receiver row, sender column, weight; by row), so that a swarm of
    thousands with a few neighbours each costs O(N + E); the dense `w` is built on first use (small swarms, the
    exact spectrum, topology documents). Immutable."""

    def __init__(self, w: object, b: object, ids: Iterable[int] = ()) -> None:
        dense = np.asarray(w, dtype=float)
        b = np.asarray(b, dtype=float).reshape(-1)
        if dense.ndim == 2:
            rows, cols = np.nonzero(dense)  # NaN and negative weights too: problems() names them
            weights = dense[rows, cols]
        else:
            rows = cols = np.zeros(0, dtype=int)
            weights = np.zeros(0)
        self._set(b, ids, rows, cols, weights, dense)

    def _set(self, b: np.ndarray, ids: Iterable[int], rows: np.ndarray, cols: np.ndarray, weights: np.ndarray,
             dense: np.ndarray | None) -> None:
        self.b = b
        self.ids = tuple(ids) or tuple(range(1, len(b) + 1))
        self._index = {a: k for k, a in enumerate(self.ids)}
        self._rows, self._cols, self._weights = rows, cols, weights  # sorted by row, then column
        self._start = np.searchsorted(rows, np.arange(len(self.ids) + 1))  # row i: edges _start[i]:_start[i + 1]
        self._dense = dense

    @classmethod
    def of(cls, w: object, b: object, ids: Iterable[int] = ()) -> "Graph":
        return cls(w, b, ids)

    @classmethod
    def from_edges(cls, ids: Iterable[int], edges: Iterable[tuple[int, int, float]], pins: Mapping[int, float]) -> "Graph":
        """Edges (receiver id, sender id, w) and pins {id: b}; raises KeyError naming an unknown id. An edge given
        twice keeps its last weight, as writing it into W would; a zero weight is no edge."""
        ids = tuple(ids)
        index = {a: k for k, a in enumerate(ids)}
        last: dict[tuple[int, int], float] = {}
        for receiver, sender, weight in edges:
            last[(index[receiver], index[sender])] = float(weight)
        b = np.zeros(len(ids))
        for aid, weight in pins.items():
            b[index[aid]] = weight
        kept = sorted((rc, x) for rc, x in last.items() if x != 0.0)
        rows = np.array([r for (r, _), _ in kept], dtype=int)
        cols = np.array([c for (_, c), _ in kept], dtype=int)
        weights = np.array([x for _, x in kept], dtype=float)
        g = cls.__new__(cls)
        g._set(b, ids, rows, cols, weights, None)
        return g

    @property
    def w(self) -> np.ndarray:
        """The dense W (N x N), built once on first use; treat it as read-only."""
        if self._dense is None:
            n = len(self.ids)
            dense = np.zeros((n, n))
            dense[self._rows, self._cols] = self._weights
            self._dense = dense
        return self._dense

    @property
    def n(self) -> int:
        return len(self.ids)

    @property
    def n_edges(self) -> int:
        return len(self._weights)

    def index(self, agent_id: int) -> int:
        return self._index[agent_id]

    def has(self, agent_id: int) -> bool:
        return agent_id in self._index

    def _row(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self._start[i], self._start[i + 1]
        return self._cols[lo:hi], self._weights[lo:hi]

    def in_neighbours(self, agent_id: int) -> dict[int, float]:
        """{sender id: w_ij} of the agents `agent_id` receives."""
        cols, weights = self._row(self._index[agent_id])
        return {self.ids[j]: float(x) for j, x in zip(cols.tolist(), weights.tolist()) if x > 0}

    def pin(self, agent_id: int) -> float:
        """b_i: the weight with which the agent hears the leader (0: it does not)."""
        return float(self.b[self._index[agent_id]])

    def edges(self) -> list[tuple[int, int, float]]:
        ids = self.ids
        rows, cols, weights = self._rows.tolist(), self._cols.tolist(), self._weights.tolist()
        return [(ids[i], ids[j], x) for i, j, x in zip(rows, cols, weights)]

    def degrees(self) -> np.ndarray:
        """d_i = sum_j w_ij (the diagonal of D, Sec. 2.1), in row order."""
        return np.bincount(self._rows, weights=self._weights, minlength=self.n)

    def replace(self, w: np.ndarray | None = None, b: np.ndarray | None = None) -> "Graph":
        if w is not None:
            return Graph(w, self.b if b is None else b, self.ids)
        g = Graph.__new__(Graph)
        g._set(np.asarray(b, dtype=float).reshape(-1) if b is not None else self.b, self.ids, self._rows, self._cols,
               self._weights, self._dense)
        return g

    def problems(self) -> list[GraphProblem]:
        """Every reason this graph cannot be flown (empty if it can)."""
        n, b = self.n, self.b
        shape = self._dense.shape if self._dense is not None else (n, n)
        if shape != (n, n) or b.shape != (n,):
            return [GraphProblem(ProblemKind.SHAPE, detail=f"W must be {n}x{n} and B {n} values for {n} agents, "
                                                           f"got shapes {shape} and {b.shape}")]
        if len(self._index) != n:
            dup = sorted({a for a in self.ids if self.ids.count(a) > 1})
            return [GraphProblem(ProblemKind.UNKNOWN_ID, tuple(dup), "ids must be unique")]
        out: list[GraphProblem] = []

        def rows_where(edge_mask: np.ndarray, row_mask: np.ndarray) -> np.ndarray:
            mask = row_mask.copy()
            mask[self._rows[edge_mask]] = True
            return mask
        bad_rows = lambda mask: tuple(self.ids[i] for i in np.nonzero(mask)[0])  # noqa: E731
        x = self._weights
        not_finite = rows_where(~np.isfinite(x), ~np.isfinite(b))
        if not_finite.any():
            out.append(GraphProblem(ProblemKind.NOT_FINITE, bad_rows(not_finite)))
        negative = rows_where(x < 0, b < 0)
        if negative.any():
            out.append(GraphProblem(ProblemKind.NEGATIVE_WEIGHT, bad_rows(negative)))
        loops = rows_where(self._rows == self._cols, np.zeros(n, dtype=bool))
        if loops.any():
            out.append(GraphProblem(ProblemKind.SELF_LOOP, bad_rows(loops)))
        if not out:
            cut = self.cut_off()
            if cut:
                out.append(GraphProblem(ProblemKind.NO_SPANNING_TREE, tuple(cut)))
        return out

    def cut_off(self, alive: Iterable[int] | None = None) -> list[int]:
        """Ids the leader cannot reach; with `alive`, only live agents relay (dead ones are not listed)."""
        live = np.ones(self.n, dtype=bool)
        if alive is not None:
            keep = set(alive)
            live = np.array([a in keep for a in self.ids], dtype=bool)
        edge = (self._weights > 0) & live[self._rows] & live[self._cols]
        unreached = _unreached(self.n, self._rows[edge], self._cols[edge], (self.b > 0) & live)
        return [self.ids[k] for k in unreached if live[k]]

    def neighbour_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Padded in-neighbour rows (0-based) and weights, (N, K) each; padding has weight 0."""
        positive = self._weights > 0
        rows, cols, weights = self._rows[positive], self._cols[positive], self._weights[positive]
        counts = np.bincount(rows, minlength=self.n)
        k = max(1, int(counts.max(initial=0)))
        idx, wt = np.zeros((self.n, k), dtype=int), np.zeros((self.n, k))
        slot = np.arange(len(rows)) - np.repeat(np.cumsum(counts) - counts, counts)  # place within its row
        idx[rows, slot], wt[rows, slot] = cols, weights
        return idx, wt

    def messaging_matrix(self) -> np.ndarray:
        return messaging_matrix(self.w, self.b)

    def euler_stable(self, gains: np.ndarray, dt: float) -> tuple[bool, float]:
        """(stable, spectral radius or its bound) of x' = -K H x under forward Euler at dt, for a graph with a
        spanning tree from the leader. Stable iff every eigenvalue lambda of K H lies strictly inside the disc
        |1 - dt lambda| < 1. Gershgorin settles most graphs in O(N + E): each row's disc (centre
        k_i (d_i + b_i), radius k_i d_i) inside the closed stability disc (|1 - dt c| + dt r <= 1) suffices,
        since an unpinned row's disc touches it only at lambda = 0, which Assumption 1 excludes. Only when
        that test fails is the exact spectrum computed."""
        k = np.asarray(gains, dtype=float)
        d = self.degrees()
        centre, radius = k * (d + self.b), k * d
        bound = float(np.max(np.abs(1.0 - dt * centre) + dt * radius)) if self.n else 0.0
        if bound <= 1.0 + 1e-12:
            return True, bound
        rho = self.euler_spectral_radius(k, dt)
        return rho < 1.0, rho

    def euler_spectral_radius(self, gains: np.ndarray, dt: float) -> float:
        """max |eig(I - dt K H)|, K = diag(gains) in row order: x' = -K H x (each consensus stage of eq. 8)
        stepped by forward Euler at dt is stable iff this is < 1 (control notes: k lambda_max(H) dt < 2)."""
        step = np.eye(self.n) - dt * np.asarray(gains, dtype=float)[:, None] * self.messaging_matrix()
        return float(np.max(np.abs(np.linalg.eigvals(step)))) if self.n else 0.0
