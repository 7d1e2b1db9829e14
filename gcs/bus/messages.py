"""Typed bus payloads, decoded and validated once at the edge (a bad one raises MessageError).

Control path (estimates, leader samples): fixed little-endian binary layouts with a kind byte and a
layout version, exact sizes, finite values. Monitoring and control-plane messages (status, topology
acknowledgements, proposals, start): small JSON documents with typed fields. The sender's id is never
in a payload: it comes from the key (see `keys`).
"""
from __future__ import annotations

import functools
import json
import math
import struct
import types
import typing
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

import numpy as np

from gcs.errors import SwarmlinkError
from gcs.scenario.topology import MAX_DOCUMENT_BYTES, TopologyDoc

LAYOUT_VERSION = 1
MAX_JSON_BYTES = 64 * 1024  # status, acks, proposals, start
MAX_ABS_VALUE = 1e6  # no position (m), speed or acceleration on the bus is near this; larger is garbage


class MessageError(SwarmlinkError, ValueError):
    """A payload that does not decode; the receiver drops and counts it."""


def _check_finite(values: tuple[float, ...], what: str) -> None:
    for x in values:
        if not (math.isfinite(x) and abs(x) < MAX_ABS_VALUE):
            raise MessageError(f"{what}: value {x!r} is not a finite number below {MAX_ABS_VALUE:g}")


def _unpack(layout: struct.Struct, kind: bytes, payload: bytes, what: str) -> tuple:
    if len(payload) != layout.size:
        raise MessageError(f"{what}: expected {layout.size} bytes, got {len(payload)}")
    values = layout.unpack(payload)
    if values[0] != kind[0]:
        raise MessageError(f"{what}: not a {what} payload (kind byte {values[0]})")
    if values[1] != LAYOUT_VERSION:
        raise MessageError(f"{what}: layout version {values[1]}, this build reads {LAYOUT_VERSION}")
    return values


# An estimate's 12 values in wire order, as a receiver also keeps them (gcs.agent.neighbours): p_hat, v_hat,
# a_hat, offset
ESTIMATE_P, ESTIMATE_V, ESTIMATE_A, ESTIMATE_F = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
ESTIMATE_VALUES = 12
LEADER_P, LEADER_V, LEADER_U = slice(0, 3), slice(3, 6), slice(6, 9)  # a leader sample's 9 values: p0, v0, u0


@dataclass(frozen=True)
class Estimate:
    """Agent i's observer output: phat_i, vhat_i, ahat_i (world ENU) and its slot f_i; seq increases per
    message, t is the sender's wall time (s)."""

    seq: int
    t: float
    p_hat: np.ndarray
    v_hat: np.ndarray
    offset: np.ndarray
    a_hat: np.ndarray = field(default_factory=lambda: np.zeros(3))

    KIND = b"E"
    LAYOUT = struct.Struct("<BBxxId12d")  # kind, version, seq, t, p_hat, v_hat, a_hat, f

    def encode(self) -> bytes:
        return self.LAYOUT.pack(self.KIND[0], LAYOUT_VERSION, self.seq & 0xFFFFFFFF, self.t, *self.p_hat.tolist(),
                                *self.v_hat.tolist(), *self.a_hat.tolist(), *self.offset.tolist())

    @classmethod
    def checked(cls, payload: bytes) -> tuple[tuple[int, float], tuple[float, ...]]:
        """((seq, t), the 12 values of ESTIMATE_*): size, kind, version and every number checked (raises
        MessageError)."""
        v = _unpack(cls.LAYOUT, cls.KIND, payload, "estimate")
        _check_finite(v[4:], "estimate")
        if not math.isfinite(v[3]):
            raise MessageError("estimate: time is not finite")
        return (v[2], v[3]), v[4:]

    @classmethod
    def of(cls, head: tuple[int, float], values: tuple[float, ...]) -> "Estimate":
        a = np.array(values)
        a.flags.writeable = False  # one decoded value may serve several subscribers (SharedDecoding)
        return cls(*head, a[ESTIMATE_P], a[ESTIMATE_V], a[ESTIMATE_F], a[ESTIMATE_A])

    @classmethod
    def decode(cls, payload: bytes) -> "Estimate":
        return cls.of(*cls.checked(payload))


@dataclass(frozen=True)
class LeaderState:
    """p0, v0, u0 (eq. 5) at leader time t_rel (s since the synchronised start; < 0 before it)."""

    seq: int
    t: float
    t_rel: float
    p: np.ndarray
    v: np.ndarray
    u: np.ndarray

    KIND = b"L"
    LAYOUT = struct.Struct("<BBxxIdd9d")  # kind, version, seq, t, t_rel, p, v, u

    def encode(self) -> bytes:
        return self.LAYOUT.pack(self.KIND[0], LAYOUT_VERSION, self.seq & 0xFFFFFFFF, self.t, self.t_rel,
                                *self.p.tolist(), *self.v.tolist(), *self.u.tolist())

    @classmethod
    def checked(cls, payload: bytes) -> tuple[tuple[int, float, float], tuple[float, ...]]:
        """((seq, t, t_rel), the 9 values of LEADER_*), every one checked (raises MessageError)."""
        v = _unpack(cls.LAYOUT, cls.KIND, payload, "leader state")
        _check_finite(v[5:], "leader state")
        if not (math.isfinite(v[3]) and math.isfinite(v[4])):
            raise MessageError("leader state: time is not finite")
        return (v[2], v[3], v[4]), v[5:]

    @classmethod
    def of(cls, head: tuple[int, float, float], values: tuple[float, ...]) -> "LeaderState":
        a = np.array(values)
        a.flags.writeable = False  # see Estimate.of
        return cls(*head, a[LEADER_P], a[LEADER_V], a[LEADER_U])

    @classmethod
    def decode(cls, payload: bytes) -> "LeaderState":
        return cls.of(*cls.checked(payload))


def load_json(payload: bytes, what: str) -> dict[str, Any]:
    """A size-checked JSON object."""
    if len(payload) > MAX_JSON_BYTES:
        raise MessageError(f"{what}: {len(payload)} bytes exceeds {MAX_JSON_BYTES}")
    try:
        d = json.loads(payload)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise MessageError(f"{what}: not JSON: {str(exc)[:80]}") from exc
    if not isinstance(d, dict):
        raise MessageError(f"{what}: expected a JSON object")
    return d


@functools.cache
def _field_types(cls: type) -> dict[str, Any]:
    """The dataclass's annotations as types (resolved once per class)."""
    return typing.get_type_hints(cls)


def _typed(cls: type, d: dict[str, Any], what: str) -> dict[str, Any]:
    """d's fields checked against the dataclass's annotations (str, int, float, bool, lists of numbers)."""
    out: dict[str, Any] = {}
    types_of = _field_types(cls)
    for f in fields(cls):
        if f.name not in d:
            if f.default is not MISSING or f.default_factory is not MISSING:
                continue
            raise MessageError(f"{what}: field {f.name!r} is missing")
        out[f.name] = _check_field(d[f.name], types_of[f.name], f"{what}.{f.name}")
    unknown = set(d) - {f.name for f in fields(cls)}
    if unknown:
        raise MessageError(f"{what}: unknown field(s) {sorted(unknown)[:5]}")
    return out


def _number(x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise MessageError(f"{what}: expected a number, got {str(x)[:40]}")
    try:
        value = float(x)
    except OverflowError:
        raise MessageError(f"{what}: number out of range") from None
    if not math.isfinite(value):
        raise MessageError(f"{what}: not finite")
    return value


def _integer(x: Any, what: str) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or abs(x) > 2**53:
        raise MessageError(f"{what}: expected an integer")
    return x


def _check_field(x: Any, tp: Any, what: str) -> Any:
    """x as a field of type `tp`: str, bool, int, float, list[int], list[float], dict[str, int], or one of these
    or None."""
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        if x is None:
            return None
        (tp,) = [a for a in args if a is not type(None)]
    elif x is None:
        raise MessageError(f"{what}: null is not allowed")
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is str:
        if not isinstance(x, str) or len(x) > 1000:
            raise MessageError(f"{what}: expected a short string")
        return x
    if tp is bool:
        if not isinstance(x, bool):
            raise MessageError(f"{what}: expected true or false")
        return x
    if tp is int:
        return _integer(x, what)
    if tp is float:
        return _number(x, what)
    if origin is list and args in ((float,), (int,)):
        if not isinstance(x, list) or len(x) > 10_000:
            raise MessageError(f"{what}: expected a list of numbers")
        return [_integer(v, what) for v in x] if args == (int,) else [_number(v, what) for v in x]
    if origin is dict and args == (str, int):
        if not isinstance(x, dict) or len(x) > 10_000:
            raise MessageError(f"{what}: expected a mapping of counts")
        return {str(k)[:40]: _integer(v, what) for k, v in x.items()}
    raise MessageError(f"{what}: unsupported field type {tp}")


class JsonMessage:
    """A dataclass carried as one JSON object, its fields validated on decode."""

    WHAT = "message"

    def encode(self) -> bytes:
        # the fields are flat (numbers, strings, lists and dicts of them): no deep copy (asdict) needed
        return json.dumps({f.name: getattr(self, f.name) for f in fields(self)}).encode()  # type: ignore[arg-type]

    @classmethod
    def decode(cls, payload: bytes):  # type: ignore[no-untyped-def]
        return cls(**_typed(cls, load_json(payload, cls.WHAT), cls.WHAT))


@dataclass(frozen=True)
class AgentStatus(JsonMessage):
    """What an agent tells monitors, about 10 times a second (its id is in the key)."""

    seq: int
    t: float  # wall time of the state below
    phase: str
    mode: str
    armed: bool
    p: list[float]
    v: list[float]
    p_hat: list[float]
    engaged_t: float | None  # wall time OFFBOARD was confirmed
    loop_hz: float
    loop_period_p99_ms: float
    stale_neighbours: list[int] = field(default_factory=list)
    dropped: int = 0
    topology_version: int = 0
    warnings: dict[str, int] = field(default_factory=dict)  # rate-limited warnings, counted by kind
    rtt_ms: float | None = None  # TIMESYNC round trip to the vehicle (median)
    gain_scale: float = 1.0  # < 1: position gains lowered, the delay is beyond what the prediction covers
    outages: int = 0  # link outages in flight so far
    failure: str | None = None  # why the agent gave up (the vehicle disarmed, refused a mode, ...)
    said: str = ""  # the vehicle's latest warning (STATUSTEXT), if recent
    gate: str = ""  # its preflight gate's verdict: pass | warn | fail ("" while checking)

    WHAT = "status"


@dataclass(frozen=True)
class TopologyAck(JsonMessage):
    """An agent runs this topology version (its id is in the key)."""

    version: int
    t: float

    WHAT = "topology ack"


@dataclass(frozen=True)
class StartSignal(JsonMessage):
    """The synchronised start: the leader's t = 0, in wall time."""

    t0: float

    WHAT = "start"


@dataclass(frozen=True)
class SwarmCommand(JsonMessage):
    """An order to every agent of the swarm from the ground (the web view's Land all / Hold all)."""

    command: str  # SwarmCommand.LAND or SwarmCommand.HOLD
    seq: int  # increases per command of one sender
    t: float  # the sender's wall time (s)

    WHAT = "swarm command"
    LAND = "land"  # the agent lands its vehicle (as at the end of a run)
    HOLD = "hold"  # the agent stops streaming and switches its vehicle to HOLD (PX4 Hold/Loiter)

    @classmethod
    def decode(cls, payload: bytes) -> "SwarmCommand":
        cmd = super().decode(payload)
        if cmd.command not in (cls.LAND, cls.HOLD):
            raise MessageError(f"swarm command: unknown command {cmd.command[:40]!r} (expected {cls.LAND} or {cls.HOLD})")
        return cmd


@dataclass(frozen=True)
class TopologyStatus:
    """The launcher's answer on topology/status: the document, who runs which version, who is alive."""

    doc: TopologyDoc
    applied: dict[int, int]  # agent id -> version it acknowledged
    apply_latency_ms: dict[int, float]  # agent id -> publication-to-acknowledgement of the current version
    alive: dict[str, list[int]]  # kind (agent, vehicle, leader) -> ids holding a liveliness token
    lost: dict[str, list[int]]  # kind -> ids whose token went away
    cut_off: list[int]  # ids the leader cannot reach in the document
    cut_off_alive: list[int]  # the same counting only live agents as relays
    rejected: int = 0  # proposals and acknowledgements refused so far

    def encode(self) -> bytes:
        return json.dumps({
            "doc": self.doc.as_dict(), "applied": {str(k): v for k, v in self.applied.items()},
            "apply_latency_ms": {str(k): v for k, v in self.apply_latency_ms.items()},
            "alive": self.alive, "lost": self.lost, "cut_off": self.cut_off, "cut_off_alive": self.cut_off_alive,
            "rejected": self.rejected}).encode()

    @classmethod
    def decode(cls, payload: bytes, ids: tuple[int, ...]) -> "TopologyStatus":
        d = _load_document(payload)
        try:
            doc = TopologyDoc.from_json(json.dumps(d["doc"]), ids)
            ints = lambda m: {int(k): int(v) for k, v in m.items()}  # noqa: E731
            return cls(doc, ints(d["applied"]), {int(k): float(v) for k, v in d["apply_latency_ms"].items()},
                       {k: [int(x) for x in v] for k, v in d["alive"].items()},
                       {k: [int(x) for x in v] for k, v in d["lost"].items()},
                       [int(x) for x in d["cut_off"]], [int(x) for x in d["cut_off_alive"]], int(d.get("rejected", 0)))
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise MessageError(f"topology status: {str(exc)[:120]}") from exc


def _load_document(payload: bytes) -> dict[str, Any]:
    if len(payload) > MAX_DOCUMENT_BYTES + MAX_JSON_BYTES:
        raise MessageError(f"topology status: {len(payload)} bytes is too large")
    try:
        d = json.loads(payload)
    except (ValueError, RecursionError) as exc:
        raise MessageError(f"topology status: not JSON: {str(exc)[:80]}") from exc
    if not isinstance(d, dict):
        raise MessageError("topology status: expected a JSON object")
    return d


@dataclass(frozen=True)
class Proposal:
    """A topology edit asked of the launcher (see gcs.scenario.topology.apply_edit)."""

    edit: dict[str, Any]
    force: bool = False

    def encode(self) -> bytes:
        return json.dumps({"edit": self.edit, "force": self.force}).encode()

    @classmethod
    def decode(cls, payload: bytes) -> "Proposal":
        d = load_json(payload, "proposal")
        if not isinstance(d.get("edit"), dict) or not isinstance(d.get("force", False), bool) or set(d) - {"edit", "force"}:
            raise MessageError('proposal: expected {"edit": {...}, "force": true|false}')
        return cls(d["edit"], d.get("force", False))


@dataclass(frozen=True)
class ProposalReply(JsonMessage):
    ok: bool
    version: int = 0
    published_wall: float = 0.0
    forced: bool = False
    cut_off: list[int] = field(default_factory=list)
    error: str = ""

    WHAT = "proposal reply"
