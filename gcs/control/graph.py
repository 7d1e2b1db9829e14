"""Communication graph (Sec. 2.1): W[i, j] > 0 means agent i receives agent j.

L = D - W with D = diag(row sums), B = diag(b_i), H = L + B.
"""
from __future__ import annotations

from collections import deque

import numpy as np


def laplacian(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=float)
    return np.diag(w.sum(axis=1)) - w


def messaging_matrix(w: np.ndarray, b: np.ndarray) -> np.ndarray:
    """H = L + B (Sec. 2.1)."""
    return laplacian(w) + np.diag(np.asarray(b, dtype=float))


def cut_off_agents(w: np.ndarray, b: np.ndarray) -> list[int]:
    """Indices (0-based) of agents the leader cannot reach (Assumption 1 fails for them).

    Information flows j -> i along w_ij > 0 and enters the graph at every b_i > 0.
    An empty list means the graph has a spanning tree rooted at the leader (all eig(H) Re > 0).
    """
    w = np.asarray(w, dtype=float)
    b = np.asarray(b, dtype=float)
    n = len(b)
    reached = [bool(b[i] > 0) for i in range(n)]
    queue = deque(i for i in range(n) if reached[i])
    while queue:
        j = queue.popleft()
        for i in range(n):
            if not reached[i] and w[i, j] > 0:
                reached[i] = True
                queue.append(i)
    return [i for i in range(n) if not reached[i]]


def validate_topology(w: np.ndarray, b: np.ndarray) -> list[str]:
    """Problems with (W, B) as readable strings (agent ids are 1-based); empty if it is usable."""
    w = np.asarray(w, dtype=float)
    b = np.asarray(b, dtype=float)
    n = len(b)
    problems: list[str] = []
    if w.shape != (n, n):
        return [f"W must be {n}x{n} for {n} agents, got shape {w.shape}"]
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
        problems.append("weights must be finite numbers")
    if np.any(w < 0) or np.any(b < 0):
        problems.append("weights must be non-negative")
    self_loops = [i + 1 for i in range(n) if w[i, i] != 0]
    if self_loops:
        problems.append(f"self-loops are not allowed (agents {self_loops})")
    if not problems:
        cut = cut_off_agents(w, b)
        if cut:
            problems.append(
                "no spanning tree from the leader (Assumption 1): agents "
                f"{[i + 1 for i in cut]} cannot be reached from the leader"
            )
    return problems
