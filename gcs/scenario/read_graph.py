"""The graph sections of a scenario file: the topology (dense, edge list or generated), its checks against the
agents and the observer gains, and the scheduled edits."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from gcs.control.graph import Graph

from .generate import TOPOLOGIES, GenerateError, TopologyRule, closest_pair, edges
from .model import AgentSpec, ControlSpec, ScheduledChange
from .reader import Node, matrix
from .topology import TopologyDoc, TopologyError, apply_edit, build as build_topology, check_stable


def topology_from_mapping(data: Any, ids: tuple[int, ...], source: str, path: str = "topology",
                          offsets: np.ndarray | None = None) -> Graph:
    """The graph over the agent ids, in one of three forms: dense {W, B}; an edge list {edges: [[i, j, w]],
    pins: [ids] | B: [...]}; or a rule {generate: ring | bidirectional-ring | k-nearest | complete, k, pins}."""
    n = Node(data, path, source)
    if "generate" in n.data:
        graph = _generated(n, ids, offsets)
    elif "edges" in n.data:
        graph = _edge_list(n, ids)
    else:
        w = matrix(n, "W", len(ids), len(ids))
        b = matrix(n, "B", len(ids), None)
        graph = Graph(w, b, ids)
    n.finish()
    problems = graph.problems()
    if problems:
        n.fail("; ".join(str(p) for p in problems))
    return graph


def _pins(n: Node, ids: tuple[int, ...]) -> dict[int, float]:
    if "B" in n.data:
        b = matrix(n, "B", len(ids), None)
        return {a: float(x) for a, x in zip(ids, b) if x != 0}
    raw = n.raw("pins", [ids[0]])
    if not isinstance(raw, list) or not raw or not all(isinstance(a, int) and not isinstance(a, bool) for a in raw):
        n.fail(f"expected a non-empty list of agent ids that hear the leader, got {raw!r}", "pins")
    unknown = [a for a in raw if a not in ids]
    if unknown:
        n.fail(f"unknown agent id(s) {unknown} (agents are {list(ids)[:8]}{'...' if len(ids) > 8 else ''})", "pins")
    return {a: 1.0 for a in raw}


def _edge_list(n: Node, ids: tuple[int, ...]) -> Graph:
    raw = n.raw("edges")
    known = set(ids)
    if not isinstance(raw, list):
        n.fail(f"expected a list of [receiver, sender, weight] entries, got {str(raw)[:80]}", "edges")
    out = []
    for k, e in enumerate(raw):
        ok = isinstance(e, (list, tuple)) and len(e) in (2, 3) and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in e)
        if not ok or e[0] not in known or e[1] not in known or (len(e) == 3 and not (math.isfinite(e[2]) and e[2] > 0)):
            n.fail(f"entry {k}: expected [receiver id, sender id, weight > 0] with ids of this swarm, got {e!r}", "edges")
        out.append((int(e[0]), int(e[1]), float(e[2]) if len(e) == 3 else 1.0))
    return Graph.from_edges(ids, out, _pins(n, ids))


def _generated(n: Node, ids: tuple[int, ...], offsets: np.ndarray | None) -> Graph:
    kind = n.string("generate", choices=TOPOLOGIES)
    k = n.integer("k", 2, min_value=1) if kind == "k-nearest" else 2
    try:
        rule = TopologyRule(kind, k, tuple(_pins(n, ids)))
        pins = {a: 1.0 for a in rule.pins}
        return Graph.from_edges(ids, edges(ids, rule, offsets if offsets is not None else np.zeros((len(ids), 3))), pins)
    except GenerateError as exc:
        n.fail(str(exc), "generate")
        raise


def check_observer_stable(top: Node, graph: Graph, control_spec: ControlSpec) -> None:
    """The scenario's observer gains on its graph at its control rate (eq. 8, forward Euler)."""
    if graph.problems():
        return
    try:
        check_stable(graph, {}, control_spec.observer, 1.0 / control_spec.rate_hz, control_spec.observer_order)
    except TopologyError as exc:
        top.fail(str(exc).removeprefix("observer_gains: ") + " on this topology", "control.observer")


def check_separation(top: Node, agents: list[AgentSpec], min_separation_m: float) -> None:
    """No two slots (nor spawn points) closer than the minimum separation."""
    if len(agents) < 2:
        return
    for what, pts in (("slots (offset_m)", [a.offset_m for a in agents]), ("spawn points", [a.spawn_m for a in agents])):
        d, i, j = closest_pair(np.asarray(pts, dtype=float))
        if d < min_separation_m:
            top.fail(f"the {what} of agents {agents[i].id} and {agents[j].id} are {d:.2f} m apart, below "
                     f"safety.min_separation_m ({min_separation_m:g} m)", "agents")


def schedule(top: Node, graph: Graph, control_spec: ControlSpec) -> tuple[ScheduledChange, ...]:
    """Scheduled topology edits, each checked in order as it will be published."""
    raw = top.raw("topology_schedule", [])
    if not isinstance(raw, list):
        top.fail(f"expected a list of {{at_s, ...edit}}, got {raw!r}", "topology_schedule")
    doc = TopologyDoc(1, graph)
    out, last_t = [], -1.0
    for k, entry in enumerate(raw):
        en = Node(entry, f"topology_schedule[{k}]", top.source)
        at_s = en.number("at_s", min_value=0)
        if at_s < last_t:
            en.fail(f"entries must be in time order ({at_s} after {last_t})", "at_s")
        force = en.raw("force", False)
        if not isinstance(force, bool):
            en.fail(f"expected true or false, got {force!r}", "force")
        edit = {key: val for key, val in entry.items() if key not in ("at_s", "force")}
        try:
            doc = build_topology(apply_edit(doc, edit), graph.ids, version=doc.version + 1, force=force,
                                 dt_s=1.0 / control_spec.rate_hz, default_gains=control_spec.observer,
                                 order=control_spec.observer_order)
        except TopologyError as exc:
            en.fail(str(exc))
        out.append(ScheduledChange(at_s=at_s, edit=edit, force=force))
        last_t = at_s
    return tuple(out)
