"""The versioned topology document and the edits users make to it (pure: no I/O)."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from gcs.control.graph import cut_off_agents, validate_topology
from gcs.control.observer import ObserverGains


class TopologyError(ValueError):
    """A topology that must not be published (unless forced, where that is allowed)."""


@dataclass(frozen=True)
class TopologyDoc:
    version: int
    w: np.ndarray  # (N, N) W[i, j] > 0: agent i+1 receives agent j+1
    b: np.ndarray  # (N,) leader pinning
    observer_gains: dict[int, ObserverGains] = field(default_factory=dict)  # agent id -> gains
    forced: bool = False

    @property
    def n(self) -> int:
        return len(self.b)

    def cut_off(self, alive: Iterable[int] | None = None) -> list[int]:
        """Agent ids the leader cannot reach, optionally counting only live agents as relays."""
        w, b = self.w.copy(), self.b.copy()
        dead = [] if alive is None else [i for i in range(self.n) if i + 1 not in set(alive)]
        for i in dead:
            w[:, i] = 0.0
            w[i, :] = 0.0
            b[i] = 0.0
        return [i + 1 for i in cut_off_agents(w, b) if i not in dead]

    def in_neighbours(self, agent_id: int) -> dict[int, float]:
        """{neighbour id: w_ij} for agent id i."""
        row = self.w[agent_id - 1]
        return {j + 1: float(row[j]) for j in range(self.n) if row[j] > 0}

    def to_json(self) -> bytes:
        return json.dumps({
            "version": self.version, "W": self.w.tolist(), "B": self.b.tolist(), "forced": self.forced,
            "observer_gains": {str(k): {"k1": g.k1, "k2": g.k2} for k, g in self.observer_gains.items()},
        }).encode()

    @classmethod
    def from_json(cls, payload: bytes | str, n_agents: int) -> "TopologyDoc":
        try:
            d = json.loads(payload)
        except (ValueError, RecursionError) as exc:
            raise TopologyError(f"topology document is not JSON: {str(exc)[:120]}") from exc
        if not isinstance(d, dict):
            raise TopologyError("topology document must be a JSON object")
        version = d.get("version", 0)
        if isinstance(version, bool) or not isinstance(version, int) or version < 0:
            raise TopologyError(f"version: expected a non-negative integer, got {version!r}")
        return build(d, n_agents, version=version, force=bool(d.get("forced", False)))


def _gains(raw: Any, n_agents: int) -> dict[int, ObserverGains]:
    if raw in (None, {}):
        return {}
    if not isinstance(raw, dict):
        raise TopologyError(f"observer_gains: expected a mapping of agent id -> {{k1, k2}}, got {raw!r}")
    out = {}
    for key, g in raw.items():
        try:
            aid = int(key)
        except (TypeError, ValueError):
            raise TopologyError(f"observer_gains: {key!r} is not an agent id") from None
        if not 1 <= aid <= n_agents:
            raise TopologyError(f"observer_gains: unknown agent id {aid} (agents are 1..{n_agents})")
        if not isinstance(g, dict) or set(g) - {"k1", "k2"}:
            raise TopologyError(f"observer_gains.{aid}: expected {{k1, k2}}, got {g!r}")
        try:
            out[aid] = ObserverGains(**{k: float(v) for k, v in g.items()})
        except (TypeError, ValueError) as exc:
            raise TopologyError(f"observer_gains.{aid}: {exc}") from exc
    return out


def build(d: dict, n_agents: int, *, version: int, force: bool) -> TopologyDoc:
    """Validate W, B and gains; a graph without a spanning tree from the leader is refused unless forced."""
    unknown = set(d) - {"version", "W", "B", "observer_gains", "forced", "scenario"}
    if unknown:
        raise TopologyError(f"unknown key(s) {sorted(unknown)} (expected W, B, observer_gains)")
    try:
        w = np.array(d.get("W"), dtype=float)
        b = np.array(d.get("B"), dtype=float)
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise TopologyError(f"W and B must be numbers: {str(exc)[:120]}") from exc
    if w.shape != (n_agents, n_agents):
        raise TopologyError(f"W: expected shape ({n_agents}, {n_agents}) for {n_agents} agents, got {w.shape}")
    if b.shape != (n_agents,):
        raise TopologyError(f"B: expected {n_agents} values, got shape {b.shape}")
    problems = validate_topology(w, b)
    spanning = [p for p in problems if "spanning tree" in p]
    hard = [p for p in problems if p not in spanning]
    if hard:
        raise TopologyError("; ".join(hard))
    if spanning and not force:
        raise TopologyError(spanning[0] + " (use --force to publish anyway)")
    return TopologyDoc(version, w, b, _gains(d.get("observer_gains"), n_agents), forced=bool(spanning))


def _index(aid: Any, n: int, what: str) -> int:
    if isinstance(aid, bool) or not isinstance(aid, int) or not 1 <= aid <= n:
        raise TopologyError(f"{what}: unknown agent id {aid!r} (agents are 1..{n})")
    return aid - 1


def _weight(w: Any, what: str) -> float:
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w > 0):
        raise TopologyError(f"{what}: weight must be a positive number, got {w!r}")
    return float(w)


def apply_edit(doc: TopologyDoc, edit: dict) -> dict:
    """An edit -> a raw document to validate with `build`. Edits: full `W` / `B` / `observer_gains`,
    `leader: [ids]` (only these hear the leader, b = 1), `cut: [[i, j]]` (agent i stops hearing j),
    `link: [[i, j, w]]` (agent i hears j with weight w, default 1)."""
    unknown = set(edit) - {"W", "B", "observer_gains", "leader", "cut", "link", "scenario", "at_s", "force"}
    if unknown:
        raise TopologyError(f"unknown key(s) {sorted(unknown)} (expected W, B, observer_gains, leader, cut, link)")
    n = doc.n
    try:
        w = np.array(edit.get("W", doc.w), dtype=float)
        b = np.array(edit.get("B", doc.b), dtype=float)
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise TopologyError(f"W and B must be numbers: {str(exc)[:120]}") from exc
    if w.shape != (n, n) or b.shape != (n,):
        raise TopologyError(f"W must be {n}x{n} and B {n} values, got shapes {w.shape} and {b.shape}")
    for key in ("cut", "link"):
        if not isinstance(edit.get(key, []), list):
            raise TopologyError(f"{key}: expected a list of [receiver, sender, ...] entries, got {edit[key]!r}")
    if "leader" in edit:
        ids = edit["leader"] if isinstance(edit["leader"], list) else [edit["leader"]]
        b = np.zeros(n)
        for aid in ids:
            b[_index(aid, n, "leader")] = 1.0
    for pair in edit.get("cut", []):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise TopologyError(f"cut: expected [receiver, sender], got {pair!r}")
        w[_index(pair[0], n, "cut"), _index(pair[1], n, "cut")] = 0.0
    for item in edit.get("link", []):
        if not isinstance(item, (list, tuple)) or len(item) not in (2, 3):
            raise TopologyError(f"link: expected [receiver, sender] or [receiver, sender, weight], got {item!r}")
        w[_index(item[0], n, "link"), _index(item[1], n, "link")] = _weight(item[2] if len(item) == 3 else 1.0, "link")
    gains = edit.get("observer_gains", {str(k): {"k1": g.k1, "k2": g.k2} for k, g in doc.observer_gains.items()})
    return {"W": w.tolist(), "B": b.tolist(), "observer_gains": gains}


def format_graph(doc: TopologyDoc) -> str:
    lines = [f"topology version {doc.version}" + ("  [FORCED: no spanning tree]" if doc.forced else "")]
    for aid in range(1, doc.n + 1):
        nb = doc.in_neighbours(aid)
        hears = ", ".join(f"{j} (w={w:g})" for j, w in sorted(nb.items())) or "nobody"
        lead = f", leader (b={doc.b[aid - 1]:g})" if doc.b[aid - 1] > 0 else ""
        lines.append(f"  agent {aid} hears: {hears}{lead}")
    return "\n".join(lines)
