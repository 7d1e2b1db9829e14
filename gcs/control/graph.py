"""The communication graph (Sec. 2.1), modelled once: W[i, j] > 0 means agent i receives agent j.

L = D - W with D = diag(row sums), B = diag(b_i), H = L + B. `Graph` speaks agent ids at every public
method (the MAVLink system ids of the vehicles, 1..N by default); rows are in `ids` order, and only
`neighbour_table` (for batch code) hands out row indices.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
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
    n = len(b)
    senders_of = [np.nonzero(w[i] > 0)[0] for i in range(n)]
    hears = [[] for _ in range(n)]  # j -> receivers i
    for i, js in enumerate(senders_of):
        for j in js:
            hears[j].append(i)
    reached = [bool(b[i] > 0) for i in range(n)]
    queue = deque(i for i in range(n) if reached[i])
    while queue:
        j = queue.popleft()
        for i in hears[j]:
            if not reached[i]:
                reached[i] = True
                queue.append(i)
    return [i for i in range(n) if not reached[i]]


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


@dataclass(frozen=True, eq=False)
class Graph:
    """W (N x N) and B (N,), rows in `ids` order. Construct with `Graph.of` or `Graph.from_edges`."""

    w: np.ndarray
    b: np.ndarray
    ids: tuple[int, ...] = ()
    _index: dict[int, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        w = np.asarray(self.w, dtype=float)
        b = np.asarray(self.b, dtype=float).reshape(-1)
        ids = tuple(self.ids) or tuple(range(1, len(b) + 1))
        object.__setattr__(self, "w", w)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "ids", ids)
        object.__setattr__(self, "_index", {a: k for k, a in enumerate(ids)})

    @classmethod
    def of(cls, w: object, b: object, ids: Iterable[int] = ()) -> "Graph":
        return cls(np.asarray(w, dtype=float), np.asarray(b, dtype=float), tuple(ids))

    @classmethod
    def from_edges(cls, ids: Iterable[int], edges: Iterable[tuple[int, int, float]], pins: Mapping[int, float]) -> "Graph":
        """Edges (receiver id, sender id, w) and pins {id: b}; raises KeyError naming an unknown id."""
        ids = tuple(ids)
        index = {a: k for k, a in enumerate(ids)}
        w, b = np.zeros((len(ids), len(ids))), np.zeros(len(ids))
        for receiver, sender, weight in edges:
            w[index[receiver], index[sender]] = weight
        for aid, weight in pins.items():
            b[index[aid]] = weight
        return cls(w, b, ids)

    @property
    def n(self) -> int:
        return len(self.ids)

    def index(self, agent_id: int) -> int:
        return self._index[agent_id]

    def has(self, agent_id: int) -> bool:
        return agent_id in self._index

    def in_neighbours(self, agent_id: int) -> dict[int, float]:
        """{sender id: w_ij} of the agents `agent_id` receives."""
        row = self.w[self._index[agent_id]]
        return {self.ids[j]: float(row[j]) for j in np.nonzero(row > 0)[0]}

    def pin(self, agent_id: int) -> float:
        """b_i: the weight with which the agent hears the leader (0: it does not)."""
        return float(self.b[self._index[agent_id]])

    def edges(self) -> list[tuple[int, int, float]]:
        return [(self.ids[i], self.ids[j], float(self.w[i, j])) for i, j in zip(*np.nonzero(self.w))]

    def replace(self, w: np.ndarray | None = None, b: np.ndarray | None = None) -> "Graph":
        return Graph(self.w if w is None else w, self.b if b is None else b, self.ids)

    def problems(self) -> list[GraphProblem]:
        """Every reason this graph cannot be flown (empty if it can)."""
        n, w, b = self.n, self.w, self.b
        if w.shape != (n, n) or b.shape != (n,):
            return [GraphProblem(ProblemKind.SHAPE, detail=f"W must be {n}x{n} and B {n} values for {n} agents, "
                                                           f"got shapes {w.shape} and {b.shape}")]
        if len(set(self.ids)) != n:
            dup = sorted({a for a in self.ids if self.ids.count(a) > 1})
            return [GraphProblem(ProblemKind.UNKNOWN_ID, tuple(dup), "ids must be unique")]
        out: list[GraphProblem] = []
        bad_rows = lambda mask: tuple(self.ids[i] for i in np.nonzero(mask)[0])  # noqa: E731
        finite = np.isfinite(w).all(axis=1) & np.isfinite(b)
        if not finite.all():
            out.append(GraphProblem(ProblemKind.NOT_FINITE, bad_rows(~finite)))
        negative = (w < 0).any(axis=1) | (b < 0)
        if negative.any():
            out.append(GraphProblem(ProblemKind.NEGATIVE_WEIGHT, bad_rows(negative)))
        loops = np.diag(w) != 0
        if loops.any():
            out.append(GraphProblem(ProblemKind.SELF_LOOP, bad_rows(loops)))
        if not out:
            cut = self.cut_off()
            if cut:
                out.append(GraphProblem(ProblemKind.NO_SPANNING_TREE, tuple(cut)))
        return out

    def cut_off(self, alive: Iterable[int] | None = None) -> list[int]:
        """Ids the leader cannot reach; with `alive`, only live agents relay (dead ones are not listed)."""
        w, b = self.w, self.b
        dead: list[int] = []
        if alive is not None:
            live = set(alive)
            dead = [k for k, a in enumerate(self.ids) if a not in live]
            if dead:
                w, b = w.copy(), b.copy()
                w[:, dead] = 0.0
                w[dead, :] = 0.0
                b[dead] = 0.0
        skip = set(dead)
        return [self.ids[k] for k in unreached_rows(w, b) if k not in skip]

    def neighbour_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Padded in-neighbour rows (0-based) and weights, (N, K) each; padding has weight 0."""
        lists = [np.nonzero(self.w[i] > 0)[0] for i in range(self.n)]
        k = max(1, max((len(x) for x in lists), default=1))
        idx, wt = np.zeros((self.n, k), dtype=int), np.zeros((self.n, k))
        for i, js in enumerate(lists):
            idx[i, : len(js)], wt[i, : len(js)] = js, self.w[i, js]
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
        d = self.w.sum(axis=1)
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
