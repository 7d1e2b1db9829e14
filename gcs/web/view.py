"""What the page is sent, and what it may send, as JSON (pure: no I/O, no clocks).

Server -> page, over the WebSocket: `hello` once, then `frame` at the frame rate, `history` (the plot
window and trails, on connect and after a replay seek), and `topology` whenever the graph, the
acknowledgements or who is alive change. Page -> server: replay controls over the WebSocket, edits and
commands as small JSON POSTs (parsed here, refused with a message that names the problem).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np
import yaml

from gcs.bus.messages import SwarmCommand, TopologyStatus
from gcs.control.formation import formation_error
from gcs.errors import InputError
from gcs.scenario.model import Scenario
from gcs.scenario.topology import MAX_DOCUMENT_BYTES, TopologyError

FRAME_HZ = 15.0  # frames per second to every page (the agents send their status at 10 Hz)
PLOT_WINDOW_S = 20.0  # the scrolling error plots
TRAIL_S = 3.0  # the trails in the top view
HISTORY_HZ = 10.0  # samples per second in a `history` message
DIGITS = 3  # mm, and mm-scale errors


class WebRequestError(InputError):
    """A request from the page that cannot be used; the page shows the message."""


def _r(x: float | None, digits: int = DIGITS) -> float | None:
    if x is None:
        return None
    x = float(x)
    return round(x, digits) if math.isfinite(x) else None


def _r3(v: Iterable[float] | None) -> list[float | None] | None:
    return None if v is None else [_r(x) for x in v]


@dataclass(frozen=True, kw_only=True)
class AgentView:
    """One agent as the page draws it: its vehicle, its slot f_i + p0, its estimate, errors and badges."""

    id: int
    seq: int  # changes when the underlying sample changes (status seq live, row index in a replay)
    t: float  # the sample's time on the page's clock (see Frame.t)
    p: Sequence[float]  # vehicle position, world ENU (m)
    p_hat: Sequence[float]  # the observer's estimate of its own slot
    slot: Sequence[float] | None  # f_i + p0 at the leader's latest position
    form_m: float  # ||p_i - f_i - p0(t)||
    obs_m: float  # ||phat_i - f_i - p0(t)||
    mode: str
    armed: bool
    phase: str
    loop_hz: float
    topology_version: int
    stale: Sequence[int] = ()
    age_s: float | None = None  # how old the sample is at frame time (live)

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "seq": self.seq, "t": _r(self.t), "p": _r3(self.p), "p_hat": _r3(self.p_hat),
                "slot": _r3(self.slot), "form": _r(self.form_m, 4), "obs": _r(self.obs_m, 4), "mode": self.mode,
                "armed": self.armed, "phase": self.phase, "hz": _r(self.loop_hz, 1), "topo": self.topology_version,
                "stale": list(self.stale), "age": _r(self.age_s)}


def placed(agent: dict[str, Any], slot: Sequence[float] | None, age_s: float | None) -> dict[str, Any]:
    """An agent's frame entry (`AgentView.as_dict`, made once per sample) with its slot and age at frame time."""
    return {**agent, "slot": _r3(slot), "age": _r(age_s)}


def errors(p: Sequence[float], p_hat: Sequence[float], offset: np.ndarray, p0: np.ndarray) -> tuple[float, float]:
    """(formation error, observer error) against p0 at the sample's time (Def. 1, eq. 7)."""
    return float(formation_error(p, offset, p0)), float(formation_error(p_hat, offset, p0))


@dataclass(frozen=True)
class Frame:
    seq: int
    t: float  # the page's clock now (live: s since the view started; replay: the flight time)
    flight_t: float | None  # s since the synchronised start, None before it
    leader: Sequence[float] | None  # p0 (m)
    agents: tuple[dict[str, Any], ...]  # AgentView.as_dict() each
    playing: bool | None = None  # replay only

    def encode(self) -> str:
        return json.dumps({"type": "frame", "seq": self.seq, "t": _r(self.t), "flight_t": _r(self.flight_t),
                           "leader": _r3(self.leader), "agents": list(self.agents), "playing": self.playing})


def hello(scenario: Scenario, mode: str, editable: bool, t_range: tuple[float, float] | None = None,
          run_name: str = "") -> str:
    return json.dumps({
        "type": "hello", "mode": mode, "name": scenario.name, "swarm_id": scenario.swarm_id, "run": run_name,
        "agents": [{"id": a.id, "offset": list(a.offset_m)} for a in scenario.agents],
        "threshold_m": scenario.criteria.settle_threshold_m, "editable": editable, "frame_hz": FRAME_HZ,
        "plot_s": PLOT_WINDOW_S, "trail_s": TRAIL_S, "t_range": list(t_range) if t_range else None,
        "commands": [SwarmCommand.LAND, SwarmCommand.HOLD]})


@dataclass(frozen=True)
class Track:
    """Past samples of one agent for the plots and the trail: time (s), errors (m), positions (m)."""

    t: Sequence[float]
    form_m: Sequence[float]
    obs_m: Sequence[float]
    p: Sequence[Sequence[float]]

    def as_dict(self) -> dict[str, Any]:
        return {"t": [_r(x) for x in self.t], "form": [_r(x, 4) for x in self.form_m],
                "obs": [_r(x, 4) for x in self.obs_m], "p": [_r3(x) for x in self.p]}


def history(tracks: dict[int, Track]) -> str:
    return json.dumps({"type": "history", "agents": {str(k): v.as_dict() for k, v in tracks.items()}})


@dataclass(frozen=True)
class EditRecord:
    """An edit made from a page: when it was asked, published, and (once every live agent acknowledged
    it) the time from the request to the last acknowledgement."""

    version: int
    requested_wall: float
    published_wall: float
    expected: tuple[int, ...]
    to_all_acks_ms: float | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"version": self.version, "requested_wall": self.requested_wall, "published_wall": self.published_wall,
                "expected": list(self.expected), "to_all_acks_ms": _r(self.to_all_acks_ms, 1)}


def acknowledged(edit: EditRecord, st: TopologyStatus) -> EditRecord:
    """The edit with its request-to-last-ack time, once every expected agent runs its version."""
    if edit.to_all_acks_ms is not None or st.doc.version != edit.version:
        return edit
    if not all(st.applied.get(i, 0) >= edit.version and i in st.apply_latency_ms for i in edit.expected):
        return edit
    last = edit.published_wall + max(st.apply_latency_ms[i] for i in edit.expected) / 1000.0
    return EditRecord(edit.version, edit.requested_wall, edit.published_wall, edit.expected,
                      (last - edit.requested_wall) * 1000.0)


@dataclass(frozen=True)
class TopologyView:
    status: TopologyStatus | None  # None: nobody serves the topology (no launcher reached)
    error: str = ""  # why there is no status
    last_edit: EditRecord | None = None
    notes: tuple[str, ...] = field(default=())

    def encode(self) -> str:
        out: dict[str, Any] = {"type": "topology", "reachable": self.status is not None, "error": self.error,
                               "last_edit": self.last_edit.as_dict() if self.last_edit else None,
                               "notes": list(self.notes)}
        st = self.status
        if st is not None:
            g = st.doc.graph
            out.update({
                "version": st.doc.version, "forced": st.doc.forced, "ids": list(g.ids),
                "edges": [{"to": i, "from": j, "w": _r(w)} for i, j, w in g.edges()],
                "pins": [{"to": a, "b": _r(g.pin(a))} for a in g.ids if g.pin(a) > 0],
                "applied": {str(k): v for k, v in st.applied.items()},
                "latency_ms": {str(k): _r(v, 1) for k, v in st.apply_latency_ms.items()},
                "alive": st.alive, "lost": st.lost, "cut_off": st.cut_off, "cut_off_alive": st.cut_off_alive})
        return json.dumps(out)


# -- requests from the page ------------------------------------------------------------------------
def _object(body: bytes, what: str, keys: set[str]) -> dict[str, Any]:
    if len(body) > MAX_DOCUMENT_BYTES:
        raise WebRequestError(f"{what}: {len(body)} bytes is more than {MAX_DOCUMENT_BYTES}")
    try:
        d = json.loads(body)
    except (ValueError, UnicodeDecodeError, RecursionError):
        raise WebRequestError(f"{what}: the request is not JSON") from None
    if not isinstance(d, dict) or set(d) - keys:
        raise WebRequestError(f"{what}: expected a JSON object with {sorted(keys)}")
    return d


def parse_edit(body: bytes) -> tuple[dict, bool]:
    """{"edit": {...}} or {"text": "<YAML or JSON topology>"}, with "force": bool -> (edit, force)."""
    d = _object(body, "topology edit", {"edit", "text", "force"})
    force = d.get("force", False)
    if not isinstance(force, bool):
        raise WebRequestError("topology edit: force must be true or false")
    if ("edit" in d) == ("text" in d):
        raise WebRequestError('topology edit: give either "edit" (leader / cut / link / W / B) or "text" (a topology file)')
    if "edit" in d:
        edit = d["edit"]
    else:
        if not isinstance(d["text"], str):
            raise WebRequestError("topology edit: text must be a string")
        try:
            edit = yaml.safe_load(d["text"])
        except yaml.YAMLError as exc:
            raise TopologyError(f"topology text: not YAML or JSON: {str(exc)[:200]}") from None
    if not isinstance(edit, dict):
        raise TopologyError("topology text: expected a mapping with W and B (or leader / cut / link edits)")
    return {k: v for k, v in edit.items() if k != "scenario"}, force


def parse_command(body: bytes) -> str:
    d = _object(body, "command", {"command"})
    cmd = d.get("command")
    if cmd not in (SwarmCommand.LAND, SwarmCommand.HOLD):
        raise WebRequestError(f"command: expected {SwarmCommand.LAND!r} or {SwarmCommand.HOLD!r}, got {str(cmd)[:40]!r}")
    return cmd


@dataclass(frozen=True)
class Playback:
    """A replay page's clock: where it is, whether it plays, how fast."""

    t: float
    playing: bool = True
    speed: float = 1.0

    def advance(self, dt: float, t_range: tuple[float, float]) -> "Playback":
        if not self.playing:
            return self
        t = self.t + dt * self.speed
        if t >= t_range[1]:
            return Playback(t_range[1], False, self.speed)
        return Playback(t, True, self.speed)

    def control(self, msg: dict[str, Any], t_range: tuple[float, float]) -> tuple["Playback", bool]:
        """Apply {"type": "seek", "t"} / {"type": "play", "on"} / {"type": "speed", "x"}; (state, sought)."""
        kind = msg.get("type")
        if kind == "seek" and _finite(msg.get("t")):
            return Playback(min(max(float(msg["t"]), t_range[0]), t_range[1]), self.playing, self.speed), True
        if kind == "play" and isinstance(msg.get("on"), bool):
            start_over = msg["on"] and self.t >= t_range[1]
            return Playback(t_range[0] if start_over else self.t, msg["on"], self.speed), start_over
        if kind == "speed" and _finite(msg.get("x")) and 0.1 <= float(msg["x"]) <= 20.0:
            return Playback(self.t, self.playing, float(msg["x"])), False
        return self, False


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
