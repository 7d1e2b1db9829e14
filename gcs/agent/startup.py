"""The agent's bounded start-up: wait for its vehicle's HEARTBEAT and first position, ask for the
streams it uses, and say precisely what is wrong when nothing (or the wrong thing) answers."""
from __future__ import annotations

import logging
import math
from typing import Callable

from gcs.errors import SwarmlinkError
from gcs.mavlink.px4 import mavlink2

from .loop import Agent
from .vehicle_client import STATE_STREAM

log = logging.getLogger(__name__)
POLL_S = 0.05
POLL_PHASE_S = 0.001


class AgentError(SwarmlinkError):
    """A start-up or flight failure with a message that says what to check."""


class Connecting:
    """One agent's start-up, stepped: HEARTBEAT, then its stream requests, then the first position."""

    def __init__(self, agent: Agent, where: str) -> None:
        self.agent, self.where = agent, where
        self.deadline = agent.clock.now() + agent.sc.control.heartbeat_timeout_s
        self.requested = False

    def step(self, now: float) -> bool:
        """True once connected; AgentError (saying what to check) on a wrong peer or the deadline."""
        agent, view, c = self.agent, self.agent.view, self.agent.sc.control
        agent.client.keep_up(now, view)
        if view.heartbeat_at is not None and not self.requested:
            agent.client.request_streams(c.frame, c.telemetry_hz)
            self.requested = True
        if view.heartbeat_at is not None and view.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
            raise AgentError(
                f"agent {agent.id}: system {agent.link.target_system} on {self.where} is not a PX4 autopilot "
                f"(HEARTBEAT autopilot {view.autopilot}, expected {mavlink2.MAV_AUTOPILOT_PX4}); its offboard "
                "semantics differ (e.g. ArduPilot reads thrust as climb rate)")
        if view.heartbeat_at is not None and view.p is not None:
            log.info("vehicle %d connected on %s (sysid %d)", agent.id, self.where, agent.link.target_system)
            return True
        if now > self.deadline:
            raise AgentError(_nothing_answered(agent, self.where))
        return False


def connect(agent: Agent, stopping: Callable[[], bool], where: str) -> None:
    """Block (bounded by control.heartbeat_timeout_s) until the vehicle's HEARTBEAT and first position arrive."""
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
    c, link, view = agent.sc.control, agent.link, agent.view
    target = link.target_system
    if view.heartbeat_at is None:
        what = "no HEARTBEAT"
        hint = f"is the vehicle running, sending to this endpoint, with MAV_SYS_ID {target}?"
        if link.counters.bad_signature:
            hint = f"{link.counters.bad_signature} frames failed the signature check: do the keys match?"
        elif link.counters.foreign:
            hint = f"{link.counters.foreign} frames came from another system id: check target_system"
    else:
        what = f"HEARTBEAT but no {mavlink2.mavlink_map[STATE_STREAM[c.frame]].msgname}"
        hint = "does the vehicle stream its position (SET_MESSAGE_INTERVAL accepted)?"
    return (f"agent {agent.id}: {what} from system {target} on {where} within {c.heartbeat_timeout_s:.0f} s; "
            f"{hint}")
