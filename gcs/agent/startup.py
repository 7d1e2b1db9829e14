"""The agent's bounded start-up: wait for its vehicle's HEARTBEAT and ask for the streams it uses. A vehicle that
never answers fails the agent's preflight gate on its HEARTBEAT row, with a sentence that says precisely what the
link saw instead (the rest of the gate runs in the loop, see `prearm`)."""
from __future__ import annotations

import logging
import math
from typing import Callable

from gcs.errors import SwarmlinkError

from .loop import Agent

log = logging.getLogger(__name__)
POLL_S = 0.05
POLL_PHASE_S = 0.001


class AgentError(SwarmlinkError):
    """A start-up or flight failure with a message that says what to check."""


class Connecting:
    """One agent's start-up, stepped: HEARTBEAT, then its stream requests."""

    def __init__(self, agent: Agent, where: str) -> None:
        self.agent, self.where = agent, where
        self.deadline = agent.clock.now() + agent.sc.control.heartbeat_timeout_s
        self.requested = False

    def step(self, now: float) -> bool:
        """True once connected, or once the deadline has passed (the agent's gate is then refused)."""
        agent, view, c = self.agent, self.agent.view, self.agent.sc.control
        agent.client.send_periodic(now, view)
        if view.heartbeat_at is not None:
            agent.client.request_streams(c.frame, c.telemetry_hz)
            log.info("vehicle %d connected on %s (sysid %d)", agent.id, self.where, agent.link.target_system)
            return True
        if now > self.deadline:
            why = _nothing_answered(agent, self.where)
            log.error("%s", why)
            agent.prearm.refuse(now, agent.clock.wall(), agent.seq, why)
            return True
        return False


def connect(agent: Agent, stopping: Callable[[], bool], where: str) -> None:
    """Block (bounded by control.heartbeat_timeout_s) until the vehicle's HEARTBEAT arrives, or refuse it."""
    c = Connecting(agent, where)
    while not stopping():
        now = agent.clock.now()
        if c.step(now):
            return
        agent.serve(min(now + POLL_S, c.deadline))
    raise AgentError(f"agent {agent.id}: stopped before the vehicle connected")


def connect_all(agents: list[Agent], stopping: Callable[[], bool], wheres: list[str]) -> None:
    """`connect` for the agents of one process, all at once (each vehicle's 1 Hz HEARTBEAT is awaited once)."""
    pending = [Connecting(a, w) for a, w in zip(agents, wheres)]
    clock = agents[0].clock
    while not stopping():
        # polls at 1 ms past whole multiples of POLL_S: never at an instant a vehicle host sends (lockstep)
        clock.sleep_until(math.floor(clock.now() / POLL_S + 1.0) * POLL_S + POLL_PHASE_S)
        for c in pending:
            c.agent.serve(c.agent.clock.now())  # what has arrived, without waiting
        now = clock.now()
        pending = [c for c in pending if not c.step(now)]
        if not pending:
            return
    raise AgentError(f"agents {[c.agent.id for c in pending]}: stopped before their vehicles connected")


def _nothing_answered(agent: Agent, where: str) -> str:
    c, link = agent.sc.control, agent.link
    target = link.target_system
    hint = f"is the vehicle running, sending to this endpoint, with MAV_SYS_ID {target}?"
    if link.counters.bad_signature:
        hint = f"{link.counters.bad_signature} frames failed the signature check: do the keys match?"
    elif link.counters.foreign:
        others = ", ".join(str(s) for s in sorted(link.counters.foreign_systems)) or "another system"
        hint = (f"{link.counters.foreign} frames came from system {others}: set MAV_SYS_ID on the vehicle, or "
                "agents[k].mavlink.target_system in the scenario")
    return f"no HEARTBEAT from system {target} on {where} within {c.heartbeat_timeout_s:.0f} s; {hint}"
