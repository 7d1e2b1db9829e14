"""The versioned topology document (graph + per-agent observer gains) and the edits users make to it.

Pure: no I/O. Shared by the scenario loader (`topology_schedule`), the launcher's topology service, the
agents and `gcs topology`. Agent ids are the graph's ids everywhere.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from gcs.control.graph import Graph, ProblemKind
from gcs.control.observer import ObserverGains, gain_bound
from gcs.errors import InputError

if TYPE_CHECKING:
    from .model import Scenario

MAX_DOCUMENT_BYTES = 1 << 20  # a topology document larger than this is refused unparsed
DOCUMENT_BASE_BYTES = 16 * 1024  # a swarm's document: this, plus room for a dense W in JSON
DOCUMENT_BYTES_PER_ENTRY = 24


def document_cap(n_agents: int) -> int:
    """The largest topology document a swarm of n can mean (bounds the parse a hostile sample can cost)."""
    return DOCUMENT_BASE_BYTES + DOCUMENT_BYTES_PER_ENTRY * n_agents * (n_agents + 2)


class TopologyReader:
    """Topology documents of one swarm decoded and validated for one control rate (the bus decodes with it,
    in Zenoh's callback thread)."""

    def __init__(self, ids: tuple[int, ...], dt_s: float | None = None, default_gains: ObserverGains | None = None,
                 order: int = 2):
        self.ids, self.dt_s, self.default_gains, self.order = ids, dt_s, default_gains, order
        self.max_bytes = document_cap(len(ids))

    def __call__(self, payload: bytes) -> "TopologyDoc":
        if len(payload) > self.max_bytes:
            raise TopologyError(f"topology document of {len(payload)} bytes exceeds {self.max_bytes} for "
                                f"{len(self.ids)} agents")
        return TopologyDoc.from_json(payload, self.ids, self.dt_s, self.default_gains, self.order)
EDIT_KEYS = frozenset({"W", "B", "observer_gains", "leader", "cut", "link"})


class TopologyError(InputError):
    """A topology that must not be published (unless forced, where that is allowed)."""


@dataclass(frozen=True)
class TopologyDoc:
    version: int
    graph: Graph
    observer_gains: dict[int, ObserverGains] = field(default_factory=dict)  # agent id -> gains
    forced: bool = False

    @property
    def ids(self) -> tuple[int, ...]:
        return self.graph.ids

    def in_neighbours(self, agent_id: int) -> dict[int, float]:
        return self.graph.in_neighbours(agent_id)

    def cut_off(self, alive: Iterable[int] | None = None) -> list[int]:
        return self.graph.cut_off(alive)

    def as_dict(self) -> dict[str, Any]:
        return {
            "version": self.version, "ids": list(self.ids), "W": self.graph.w.tolist(), "B": self.graph.b.tolist(),
            "forced": self.forced,
            "observer_gains": {str(k): {"k1": g.k1, "k2": g.k2, "k3": g.k3} for k, g in self.observer_gains.items()},
        }

    def to_json(self) -> bytes:
        return json.dumps(self.as_dict()).encode()

    @classmethod
    def from_json(cls, payload: bytes | str, ids: tuple[int, ...], dt_s: float | None = None,
                  default_gains: ObserverGains | None = None, order: int = 2) -> "TopologyDoc":
        if len(payload) > MAX_DOCUMENT_BYTES:
            raise TopologyError(f"topology document of {len(payload)} bytes exceeds {MAX_DOCUMENT_BYTES}")
        try:
            d = json.loads(payload)
        except (ValueError, RecursionError) as exc:
            raise TopologyError(f"topology document is not JSON: {str(exc)[:120]}") from exc
        if not isinstance(d, dict):
            raise TopologyError("topology document must be a JSON object")
        version = d.get("version", 0)
        if isinstance(version, bool) or not isinstance(version, int) or version < 0:
            raise TopologyError(f"version: expected a non-negative integer, got {version!r}")
        if "ids" in d and d["ids"] != list(ids):
            raise TopologyError(f"ids: the document is for agents {str(d['ids'])[:80]}, this swarm is {list(ids)}")
        return build(d, ids, version=version, force=bool(d.get("forced", False)), dt_s=dt_s,
                     default_gains=default_gains, order=order)


def _gains(raw: Any, ids: tuple[int, ...]) -> dict[int, ObserverGains]:
    if raw in (None, {}):
        return {}
    if not isinstance(raw, dict):
        raise TopologyError(f"observer_gains: expected a mapping of agent id -> {{k1, k2, k3}}, got {raw!r}")
    out = {}
    for key, g in raw.items():
        try:
            aid = int(key)
        except (TypeError, ValueError):
            raise TopologyError(f"observer_gains: {key!r} is not an agent id") from None
        if aid not in ids:
            raise TopologyError(f"observer_gains: unknown agent id {aid} (agents are {list(ids)})")
        if not isinstance(g, dict) or set(g) - {"k1", "k2", "k3"}:
            raise TopologyError(f"observer_gains.{aid}: expected {{k1, k2, k3}}, got {g!r}")
        try:
            out[aid] = ObserverGains(**{k: float(v) for k, v in g.items()})
        except (TypeError, ValueError, OverflowError) as exc:
            raise TopologyError(f"observer_gains.{aid}: {exc}") from exc
    return out


def _matrices(d: dict, default: Graph | None, n: int) -> tuple[np.ndarray, np.ndarray]:
    try:
        w = np.array(d["W"] if "W" in d or default is None else default.w, dtype=float)
        b = np.array(d["B"] if "B" in d or default is None else default.b, dtype=float)
    except (TypeError, ValueError, OverflowError, RecursionError, KeyError) as exc:
        raise TopologyError(f"W and B must be numbers: {str(exc)[:120]}") from exc
    if w.shape != (n, n):
        raise TopologyError(f"W: expected shape ({n}, {n}) for {n} agents, got {w.shape}")
    if b.shape != (n,):
        raise TopologyError(f"B: expected {n} values, got shape {b.shape}")
    return w, b


def build(d: dict, ids: tuple[int, ...], *, version: int, force: bool, dt_s: float | None = None,
          default_gains: ObserverGains | None = None, order: int = 2) -> TopologyDoc:
    """Validate W, B and gains; a graph without a spanning tree from the leader is refused unless forced.
    With the control period `dt_s`, observer gains that make eq. 8's forward-Euler step unstable on this
    graph are refused too."""
    unknown = set(d) - {"version", "ids", "W", "B", "observer_gains", "forced", "scenario"}
    if unknown:
        raise TopologyError(f"unknown key(s) {sorted(unknown)} (expected W, B, observer_gains)")
    w, b = _matrices(d, None, len(ids))
    graph = Graph(w, b, ids)
    problems = graph.problems()
    hard = [p for p in problems if p.kind is not ProblemKind.NO_SPANNING_TREE]
    if hard:
        raise TopologyError("; ".join(str(p) for p in hard))
    if problems and not force:
        raise TopologyError(f"{problems[0]} (use --force to publish anyway)")
    gains = _gains(d.get("observer_gains"), ids)
    if dt_s is not None and not problems:
        check_stable(graph, gains, default_gains or ObserverGains(), dt_s, order)
    return TopologyDoc(version, graph, gains, forced=bool(problems))


def check_stable(graph: Graph, gains: dict[int, ObserverGains], default: ObserverGains, dt_s: float,
                 order: int = 2) -> None:
    """Refuse observer gains that make the observer's forward-Euler step unstable on this graph (TopologyError):
    each level m of the error system (eq. 8, and the order-3 chain) has eigenvalues 1 - dt k_m lam, lam those of H."""
    for m, stage in enumerate(("k1", "k2", "k3")[:order]):
        k = np.array([gains.get(a, default).of_order(order)[m] for a in graph.ids])
        stable, rho = graph.euler_stable(k, dt_s)
        if not stable:
            bound = f" (with equal gains: k < {gain_bound(graph.messaging_matrix(), dt_s):.4g})" if graph.n <= 2000 else ""
            raise TopologyError(f"{stage} = {k.max():g} makes the observer diverge at the "
                                f"{1 / dt_s:g} Hz control rate: every |1 - dt k lam| must be < 1 over the eigenvalues "
                                f"lam of H (spectral radius {rho:.3f}){bound}")


def _row(aid: Any, doc: TopologyDoc, what: str) -> int:
    if isinstance(aid, bool) or not isinstance(aid, int) or not doc.graph.has(aid):
        raise TopologyError(f"{what}: unknown agent id {aid!r} (agents are {list(doc.ids)})")
    return doc.graph.index(aid)


def _weight(w: Any, what: str) -> float:
    if isinstance(w, bool) or not isinstance(w, (int, float)) or not (math.isfinite(w) and w > 0):
        raise TopologyError(f"{what}: weight must be a positive number, got {w!r}")
    return float(w)


def apply_edit(doc: TopologyDoc, edit: dict) -> dict:
    """An edit -> a raw document to validate with `build`. Edits: full `W` / `B` / `observer_gains`,
    `leader: [ids]` (only these hear the leader, b = 1), `cut: [[i, j]]` (agent i stops hearing j),
    `link: [[i, j, w]]` (agent i hears j with weight w, default 1)."""
    unknown = set(edit) - EDIT_KEYS - {"scenario", "at_s", "force"}
    if unknown:
        raise TopologyError(f"unknown key(s) {sorted(unknown)} (expected W, B, observer_gains, leader, cut, link)")
    w, b = _matrices(edit, doc.graph, doc.graph.n)
    for key in ("cut", "link"):
        if not isinstance(edit.get(key, []), list):
            raise TopologyError(f"{key}: expected a list of [receiver, sender, ...] entries, got {edit[key]!r}")
    if "leader" in edit:
        pinned = edit["leader"] if isinstance(edit["leader"], list) else [edit["leader"]]
        b = np.zeros(doc.graph.n)
        for aid in pinned:
            b[_row(aid, doc, "leader")] = 1.0
    for pair in edit.get("cut", []):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise TopologyError(f"cut: expected [receiver, sender], got {pair!r}")
        w[_row(pair[0], doc, "cut"), _row(pair[1], doc, "cut")] = 0.0
    for item in edit.get("link", []):
        if not isinstance(item, (list, tuple)) or len(item) not in (2, 3):
            raise TopologyError(f"link: expected [receiver, sender] or [receiver, sender, weight], got {item!r}")
        w[_row(item[0], doc, "link"), _row(item[1], doc, "link")] = _weight(item[2] if len(item) == 3 else 1.0, "link")
    gains = edit.get("observer_gains", {str(k): {"k1": g.k1, "k2": g.k2} for k, g in doc.observer_gains.items()})
    return {"W": w.tolist(), "B": b.tolist(), "observer_gains": gains}


def format_graph(doc: TopologyDoc) -> str:
    lines = [f"topology version {doc.version}" + ("  [FORCED: no spanning tree]" if doc.forced else "")]
    for aid in doc.ids:
        nb = doc.in_neighbours(aid)
        hears = ", ".join(f"{j} (w={w:g})" for j, w in sorted(nb.items())) or "nobody"
        b = doc.graph.pin(aid)
        lead = f", leader (b={b:g})" if b > 0 else ""
        lines.append(f"  agent {aid} hears: {hears}{lead}")
    return "\n".join(lines)


def scheduled_documents(scenario: "Scenario") -> list[tuple[float, TopologyDoc]]:
    """(time after the synchronised start, document) of each change of the scenario's topology_schedule, built
    as the launcher builds them (versions 2, 3, ...)."""
    doc, out = TopologyDoc(1, scenario.topology), []
    for change in scenario.topology_schedule:
        doc = build(apply_edit(doc, change.edit), scenario.ids, version=doc.version + 1, force=change.force,
                    dt_s=1.0 / scenario.control.rate_hz, default_gains=scenario.control.observer,
                    order=scenario.control.observer_order)
        out.append((change.at_s, doc))
    return out
