"""Large scenarios without hand-written matrices: formation slots on a shape, and communication graphs by
rule, as edge lists. Pure. Used by `gcs scenario new` (which writes a commented file) and by the loader,
which accepts the same generators inline: `topology: {generate: k-nearest, k: 2, pins: [1, 9]}`.

Shapes (offsets f_i about the leader, z = 0): circle (neighbours `spacing` apart on the circle), grid
(a square-ish lattice of pitch `spacing`), line (along x). Topologies (W[i, j] > 0: i hears j):
  ring                 i hears i+1 (the last hears the first)
  bidirectional-ring   i hears i-1 and i+1
  k-nearest:K          i hears its K nearest slots (ties by id)
  complete             everyone hears everyone
Pins: the agents that hear the leader (b_i = 1).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SHAPES = ("circle", "grid", "line")
TOPOLOGIES = ("ring", "bidirectional-ring", "k-nearest", "complete")


class GenerateError(ValueError):
    """A generator asked for something it cannot build; the message says what."""


@dataclass(frozen=True)
class TopologyRule:
    kind: str  # one of TOPOLOGIES
    k: int = 2  # k-nearest only
    pins: tuple[int, ...] = (1,)  # agent ids that hear the leader

    def __post_init__(self) -> None:
        if self.kind not in TOPOLOGIES:
            raise GenerateError(f"unknown topology {self.kind!r}: expected one of {', '.join(TOPOLOGIES)}")
        if self.kind == "k-nearest" and self.k < 1:
            raise GenerateError(f"k-nearest needs k >= 1, got {self.k}")
        if not self.pins:
            raise GenerateError("at least one agent must hear the leader (pins)")

    @classmethod
    def parse(cls, text: str, pins: tuple[int, ...]) -> "TopologyRule":
        """`ring`, `bidirectional-ring`, `complete` or `k-nearest:K`."""
        kind, _, k = text.partition(":")
        if kind == "k-nearest":
            try:
                k_n = int(k or "2")
            except ValueError:
                raise GenerateError(f"--topology {text}: K must be an integer >= 1, e.g. k-nearest:2") from None
            if k_n < 1:
                raise GenerateError(f"--topology {text}: K must be an integer >= 1, e.g. k-nearest:2")
            return cls(kind, k_n, pins)
        if k:
            raise GenerateError(f"{kind} takes no parameter, got {text!r}")
        return cls(kind, 2, pins)


def slots(n: int, shape: str, spacing_m: float) -> np.ndarray:
    """(n, 3) formation offsets f_i, neighbours `spacing_m` apart, centred on the leader."""
    if shape not in SHAPES:
        raise GenerateError(f"unknown shape {shape!r}: expected one of {', '.join(SHAPES)}")
    if not (n >= 1 and math.isfinite(spacing_m) and spacing_m > 0):
        raise GenerateError(f"need at least one agent and a spacing > 0, got {n} and {spacing_m}")
    k = np.arange(n)
    if shape == "circle":
        if n == 1:
            return np.zeros((1, 3))
        radius = spacing_m / (2.0 * math.sin(math.pi / n))  # the chord between neighbours is the spacing
        a = 2.0 * math.pi * k / n
        return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1)
    if shape == "grid":
        cols = math.ceil(math.sqrt(n))
        x, y = (k % cols) * spacing_m, (k // cols) * spacing_m
        return np.stack([x - x.mean(), y - y.mean(), np.zeros(n)], axis=1)
    x = k * spacing_m
    return np.stack([x - x.mean(), np.zeros(n), np.zeros(n)], axis=1)


def edges(ids: tuple[int, ...], rule: TopologyRule, offsets: np.ndarray) -> list[tuple[int, int, float]]:
    """(receiver id, sender id, w) of the rule over these agents (rows in `ids` order)."""
    n = len(ids)
    unknown = [p for p in rule.pins if p not in ids]
    if unknown:
        raise GenerateError(f"pins {unknown} are not agent ids (agents are {ids[0]}..{ids[-1]})")
    out: list[tuple[int, int, float]] = []
    if n == 1:
        return out
    if rule.kind == "ring":
        out = [(ids[i], ids[(i + 1) % n], 1.0) for i in range(n)]
    elif rule.kind == "bidirectional-ring":
        pairs = {(i, (i + 1) % n) for i in range(n)} | {(i, (i - 1) % n) for i in range(n)}
        out = [(ids[i], ids[j], 1.0) for i, j in sorted(pairs) if i != j]
    elif rule.kind == "complete":
        out = [(ids[i], ids[j], 1.0) for i in range(n) for j in range(n) if i != j]
    else:
        order = k_nearest(np.asarray(offsets, dtype=float)[:, :2], min(rule.k, n - 1))
        out = [(ids[i], ids[int(j)], 1.0) for i in range(n) for j in order[i]]
    return out


def k_nearest(xy: np.ndarray, k: int) -> np.ndarray:
    """(n, k): each point's k nearest others in the plane, nearest first, a tie going to the lower index.
    Points are bucketed in square cells holding ~k each; each point searches rings of cells outwards until
    its k-th distance is inside the rings searched (every point that close is then among the candidates)."""
    n = len(xy)
    span = np.ptp(xy, axis=0)
    cell = max(math.sqrt(max(span[0], 0.0) * max(span[1], 0.0) * k / n), float(span.max()) * k / n, 1e-9)
    keys = np.floor((xy - xy.min(axis=0)) / cell).astype(np.int64)
    buckets: dict[tuple[int, int], list[int]] = {}
    for i, (cx, cy) in enumerate(keys.tolist()):
        buckets.setdefault((cx, cy), []).append(i)
    out = np.empty((n, k), dtype=np.int64)
    for i, (cx, cy) in enumerate(keys.tolist()):
        cand: list[int] = []
        r = 0
        while True:
            for dx in range(-r, r + 1):
                for dy in ((-r, r) if abs(dx) != r else range(-r, r + 1)):
                    cand.extend(buckets.get((cx + dx, cy + dy), ()))
            if len(cand) > k:
                others = np.array([j for j in cand if j != i])
                d = np.linalg.norm(xy[others] - xy[i], axis=1)
                order = np.lexsort((others, d))[:k]
                if d[order[-1]] <= r * cell or len(others) == n - 1:
                    out[i] = others[order]
                    break
            r += 1
    return out


def closest_pair(offsets: np.ndarray) -> tuple[float, int, int]:
    """(distance, i, j), i < j, of the two closest points (rows): sorted along their widest axis, each point is
    compared with the k-th next one, k = 1, 2, ..., until the gap along that axis alone exceeds the best distance
    found (no pair further apart in the order can be closer). O(N log N) for a formation's slots."""
    pts = np.asarray(offsets, dtype=float)
    n = len(pts)
    if n < 2:
        return math.inf, 0, 0
    axis = int(np.argmax(np.ptp(pts, axis=0)))
    order = np.argsort(pts[:, axis], kind="stable")
    p = pts[order]
    x = p[:, axis]
    best = (math.inf, 0, 0)
    for k in range(1, n):
        if float((x[k:] - x[:-k]).min()) >= best[0]:
            break
        d = np.linalg.norm(p[k:] - p[:-k], axis=1)
        r = int(np.argmin(d))
        if d[r] < best[0]:
            i, j = int(order[r]), int(order[r + k])
            best = (float(d[r]), min(i, j), max(i, j))
    return best
