"""Reading the `links:` section (see `impairments` for its meaning) with the located errors of `reader`."""
from __future__ import annotations

from dataclasses import replace
from typing import Any

from .impairments import JITTER_KINDS, LEADER, Blackout, Burst, Impairment, LinksSpec, MavlinkImpairment
from .reader import Node

IMPAIRMENT_KEYS = ("delay_ms", "jitter_ms", "jitter", "loss", "burst", "duplicate", "reorder", "blackouts")
ZENOH_KEYS = ("delay_ms", "jitter_ms", "jitter", "loss", "burst", "blackouts")


def _probability(n: Node, key: str, default: float) -> float:
    val = n.number(key, default, min_value=0)
    if val > 1:
        n.fail(f"expected a probability in [0, 1], got {val}", key)
    return val


def _impairment(n: Node, base: Impairment, keys: tuple[str, ...] = IMPAIRMENT_KEYS) -> Impairment:
    kw: dict[str, Any] = {}
    if "delay_ms" in keys:
        kw["delay_ms"] = n.number("delay_ms", base.delay_ms, min_value=0)
    if "jitter_ms" in keys:
        kw["jitter_ms"] = n.number("jitter_ms", base.jitter_ms, min_value=0)
        kw["jitter"] = n.string("jitter", base.jitter, JITTER_KINDS)
    if "loss" in keys:
        kw["loss"] = _probability(n, "loss", base.loss)
    if "burst" in keys and n.raw("burst", None) is not None:
        bn = n.node("burst")
        kw["burst"] = Burst(p_enter=_probability(bn, "p_enter", 0.0), p_leave=_probability(bn, "p_leave", 1.0),
                            loss_in_burst=_probability(bn, "loss_in_burst", 1.0))
        if kw["burst"].p_leave <= 0:
            bn.fail("p_leave must be > 0 (a burst that never ends is a blackout: use blackouts)", "p_leave")
        bn.finish()
    if "duplicate" in keys:
        kw["duplicate"] = _probability(n, "duplicate", base.duplicate)
    if "reorder" in keys:
        kw["reorder"] = _probability(n, "reorder", base.reorder)
    if "blackouts" in keys and n.raw("blackouts", None) is not None:
        raw = n.raw("blackouts")
        if not isinstance(raw, list):
            n.fail(f"expected a list of {{at_s, for_s}}, got {raw!r}", "blackouts")
        outs = []
        for k, entry in enumerate(raw):
            en = Node(entry, f"{n.path}.blackouts[{k}]", n.source)
            outs.append(Blackout(en.number("at_s", min_value=0), en.number("for_s", positive=True)))
            en.finish()
        kw["blackouts"] = tuple(outs)
    return replace(base, **kw)


def _sub(parent: Node, key: str, base: Impairment, keys: tuple[str, ...] = IMPAIRMENT_KEYS) -> Impairment:
    sub = parent.node(key)
    out = _impairment(sub, base, keys)
    sub.finish()
    return out


def _mavlink(n: Node, base: MavlinkImpairment) -> MavlinkImpairment:
    """Keys at this level apply to both directions; `up` and `down` override one direction."""
    up = _sub(n, "up", _impairment(n, base.up))
    down = _sub(n, "down", _impairment(n, base.down))
    n.finish()
    return MavlinkImpairment(up, down)


def _agent_key(n: Node, key: Any, ids: tuple[int, ...]) -> int:
    try:
        aid = int(key)
    except (TypeError, ValueError):
        aid = -1
    if aid not in ids or isinstance(key, bool):
        n.fail(f"unknown agent id {key!r} (agents are {list(ids)})", str(key))
    return aid


def parse_links(n: Node, ids: tuple[int, ...]) -> LinksSpec:
    seed = n.integer("seed", 0, min_value=0)
    mavlink = _mavlink(n.node("mavlink"), MavlinkImpairment())
    zenoh = _sub(n, "zenoh", Impairment(), ZENOH_KEYS)
    per_m: dict[int, MavlinkImpairment] = {}
    per_z: dict[int, Impairment] = {}
    an = n.node("agents")
    for key in list(an.data):
        aid = _agent_key(an, key, ids)
        one = an.node(key)
        if "mavlink" in one.data:
            per_m[aid] = _mavlink(one.node("mavlink"), mavlink)
        if "zenoh" in one.data:
            per_z[aid] = _sub(one, "zenoh", zenoh, ZENOH_KEYS)
        one.finish()
    an.finish()
    edges: dict[tuple[int, int], Impairment] = {}
    raw_edges = n.raw("edges", [])
    if not isinstance(raw_edges, list):
        n.fail(f"expected a list of {{receiver, sender, ...}}, got {raw_edges!r}", "edges")
    for k, entry in enumerate(raw_edges):
        en = Node(entry, f"{n.path}.edges[{k}]", n.source)
        receiver = _agent_key(en, en.raw("receiver"), ids)
        sender_raw = en.raw("sender")
        sender = LEADER if sender_raw == "leader" else _agent_key(en, sender_raw, ids)
        edges[(receiver, sender)] = _impairment(en, per_z.get(receiver, zenoh), ZENOH_KEYS)
        en.finish()
    n.finish()
    return LinksSpec(seed, mavlink, per_m, zenoh, per_z, edges)
