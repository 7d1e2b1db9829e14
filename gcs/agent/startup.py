"""The agent's bounded start-up: wait for its vehicle's HEARTBEAT and first position, ask for the
streams it uses, and say precisely what is wrong when nothing (or the wrong thing) answers."""
from __future__ import annotations

import logging
from typing import Callable

from gcs.errors import SwarmlinkError
from gcs.mavlink.px4 import mavlink2

from .loop import Agent
from .vehicle_client import STATE_STREAM

log = logging.getLogger(__name__)
POLL_S = 0.05


class AgentError(SwarmlinkError):
    """A start-up or flight failure with a message that says what to check."""


def connect(agent: Agent, stopping: Callable[[], bool], where: str) -> None:
    """Block (bounded by control.heartbeat_timeout_s) until the vehicle's HEARTBEAT and first position arrive."""
    c, link, view = agent.sc.control, agent.link, agent.view
    deadline = agent.clock.now() + c.heartbeat_timeout_s
    requested = False
    target = link.target_system
    while not stopping():
        now = agent.clock.now()
        agent.client.keep_up(now, view)
        if view.heartbeat_at is not None and not requested:
            agent.client.request_streams(c.frame, c.telemetry_hz)
            requested = True
        if view.heartbeat_at is not None and view.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
            raise AgentError(
                f"agent {agent.id}: system {target} on {where} is not a PX4 autopilot (HEARTBEAT autopilot "
                f"{view.autopilot}, expected {mavlink2.MAV_AUTOPILOT_PX4}); its offboard semantics differ "
                "(e.g. ArduPilot reads thrust as climb rate)")
        if view.heartbeat_at is not None and view.p is not None:
            log.info("vehicle %d connected on %s (sysid %d)", agent.id, where, target)
            return
        if now > deadline:
            raise AgentError(_nothing_answered(agent, where))
        agent.serve(min(now + POLL_S, deadline))
    raise AgentError(f"agent {agent.id}: stopped before the vehicle connected")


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
