"""Bus payloads: small JSON documents, validated on decode (a bad one raises MessageError)."""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


class MessageError(ValueError):
    """A payload that does not decode; the receiver drops and counts it."""


def _vec(d: dict, key: str) -> np.ndarray:
    v = d.get(key)
    if not isinstance(v, list) or len(v) != 3 or not all(_finite(x) for x in v):
        raise MessageError(f"field {key!r}: expected 3 finite numbers, got {str(v)[:80]}")
    return np.array(v, dtype=float)


def _finite(x: object) -> bool:
    """A finite float-sized number (a 400-digit integer is not)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _num(d: dict, key: str) -> float:
    v = d.get(key)
    if not _finite(v):
        raise MessageError(f"field {key!r}: expected a finite number, got {str(v)[:80]}")
    return float(v)


def _load(payload: bytes) -> dict:
    try:
        d = json.loads(payload)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        raise MessageError(f"not JSON: {exc}") from exc
    if not isinstance(d, dict):
        raise MessageError("expected a JSON object")
    return d


@dataclass(frozen=True)
class Estimate:
    """phat_i, vhat_i (world ENU) and f_i of agent i; seq increases per message, t is wall time (s)."""

    agent_id: int
    seq: int
    t: float
    p_hat: np.ndarray
    v_hat: np.ndarray
    offset: np.ndarray

    def encode(self) -> bytes:
        return json.dumps(
            {
                "id": self.agent_id,
                "seq": self.seq,
                "t": self.t,
                "p_hat": self.p_hat.tolist(),
                "v_hat": self.v_hat.tolist(),
                "f": self.offset.tolist(),
            }
        ).encode()

    @classmethod
    def decode(cls, payload: bytes) -> "Estimate":
        d = _load(payload)
        return cls(int(_num(d, "id")), int(_num(d, "seq")), _num(d, "t"), _vec(d, "p_hat"), _vec(d, "v_hat"), _vec(d, "f"))


@dataclass(frozen=True)
class LeaderState:
    """p0, v0, u0 (eq. 5) at leader time t_rel (s since the synchronised start; < 0 before it)."""

    seq: int
    t: float
    t_rel: float
    p: np.ndarray
    v: np.ndarray
    u: np.ndarray

    def encode(self) -> bytes:
        return json.dumps(
            {"seq": self.seq, "t": self.t, "t_rel": self.t_rel, "p": self.p.tolist(), "v": self.v.tolist(), "u": self.u.tolist()}
        ).encode()

    @classmethod
    def decode(cls, payload: bytes) -> "LeaderState":
        d = _load(payload)
        return cls(int(_num(d, "seq")), _num(d, "t"), _num(d, "t_rel"), _vec(d, "p"), _vec(d, "v"), _vec(d, "u"))


@dataclass(frozen=True)
class AgentStatus:
    """What an agent tells monitors, about 10 times a second."""

    agent_id: int
    seq: int
    t: float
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

    def encode(self) -> bytes:
        return json.dumps(asdict(self)).encode()

    @classmethod
    def decode(cls, payload: bytes) -> "AgentStatus":
        d = _load(payload)
        try:
            return cls(**d)
        except TypeError as exc:
            raise MessageError(f"bad status fields: {exc}") from exc


def encode_json(d: dict[str, Any]) -> bytes:
    return json.dumps(d).encode()


def decode_json(payload: bytes) -> dict[str, Any]:
    return _load(payload)


def decode_start(payload: bytes) -> float:
    """The synchronised start: {"t0": wall time}."""
    d = _load(payload)
    t0 = d.get("t0")
    if not _finite(t0):
        raise MessageError(f"start: expected t0 as a number, got {str(t0)[:80]}")
    return float(t0)
