"""The messages of a swarm's start: each agent's preflight gate of its vehicle (`PreflightReport` of `GateCheck`s)
and the coordinator's word on the start (`SwarmStage`). JSON, validated on decode like `messages`."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from typing import Any

from .messages import JsonMessage, MessageError, _check_field, _number, load_json


STAGES = ("checking", "arming", "flying", "landing", "aborted")


@dataclass(frozen=True)
class SwarmStage(JsonMessage):
    """The coordinator's word on the start, re-sent twice a second: `checking` (waiting for every agent's
    preflight gate), `arming` (every vehicle passed: arm and engage OFFBOARD), `flying` (the synchronised start
    is on `start`), `landing` (the end of the flight) or `aborted` (a gate refused, or a vehicle was lost)."""

    seq: int
    t: float  # the coordinator's wall time (s)
    stage: str
    waiting_for: list[int] = field(default_factory=list)  # agents the coordinator still waits for
    reason: str = ""

    WHAT = "swarm stage"

    @classmethod
    def decode(cls, payload: bytes) -> "SwarmStage":
        msg = super().decode(payload)
        if msg.stage not in STAGES:
            raise MessageError(f"swarm stage: unknown stage {msg.stage[:40]!r} (expected one of {', '.join(STAGES)})")
        return msg


CHECK_STATES = ("pass", "warn", "fail")
MAX_CHECKS = 32
MAX_CHECK_TEXT = 300


@dataclass(frozen=True)
class GateCheck:
    """One line of a vehicle's preflight gate: what was checked, what was seen and wanted, the verdict and, for a
    warning or a failure, the sentence that says what is wrong."""

    name: str
    state: str  # pass | warn | fail
    seen: str
    wanted: str = ""
    sentence: str = ""


@dataclass(frozen=True)
class PreflightReport:
    """Agent i's preflight gate of its vehicle (its id is in the key). `final` False: still waiting for answers."""

    t: float
    system_id: int
    checks: tuple[GateCheck, ...]
    final: bool = True

    @property
    def verdict(self) -> str:
        states = {c.state for c in self.checks}
        return "fail" if "fail" in states else "warn" if "warn" in states else "pass"

    def failing(self, state: str = "fail") -> list[GateCheck]:
        return [c for c in self.checks if c.state == state]

    def encode(self) -> bytes:
        return json.dumps({"t": self.t, "system_id": self.system_id, "final": self.final,
                           "checks": [vars(c) for c in self.checks]}).encode()

    @classmethod
    def decode(cls, payload: bytes) -> "PreflightReport":
        d = load_json(payload, "preflight report")
        if set(d) != {"t", "system_id", "final", "checks"}:
            raise MessageError(f"preflight report: expected fields t, system_id, final, checks, got {sorted(d)[:6]}")
        checks = d["checks"]
        if not isinstance(checks, list) or len(checks) > MAX_CHECKS:
            raise MessageError(f"preflight report: checks: expected a list of at most {MAX_CHECKS}")
        out = []
        for k, c in enumerate(checks):
            what = f"preflight report: checks[{k}]"
            if not isinstance(c, dict) or not set(c) <= {f.name for f in fields(GateCheck)} or "name" not in c:
                raise MessageError(f"{what}: expected an object with name, state, seen, wanted, sentence")
            item = GateCheck(**{k2: _short_text(v, f"{what}.{k2}") for k2, v in c.items()})
            if item.state not in CHECK_STATES:
                raise MessageError(f"{what}: state {item.state[:20]!r} is not one of {', '.join(CHECK_STATES)}")
            out.append(item)
        return cls(_number(d["t"], "preflight report.t"), _check_field(d["system_id"], int, "preflight report.system_id"),
                   tuple(out), _check_field(d["final"], bool, "preflight report.final"))


def _short_text(x: Any, what: str) -> str:
    if not isinstance(x, str) or len(x) > MAX_CHECK_TEXT:
        raise MessageError(f"{what}: expected a string of at most {MAX_CHECK_TEXT} characters")
    return x
