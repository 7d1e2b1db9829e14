"""The agent loop, for one agent or several in one process (`gcs agent --id 2`, `gcs agent --ids 1-16`).

A lone agent is a host of one: the same paced loop, the same law call, the same records. Every hosted agent is a
whole `Agent`: its own MAVLink link (socket, codec, sequence numbers, tlog), its own Zenoh subscriptions for its
in-neighbours only (the graph stays enforced by the transport), its own offboard sequencer, compensator, guard and
records. What several share is what costs a process its CPU: one Zenoh session, and one loop that wakes once per
control period for all of them (not once per datagram), drains every link and ticks every agent, the paper's law
for all of them in one vectorised call (`batch.py`), then writes their records and status lines in the slack before
the next tick (`deferred.py`). The grid is phase-locked to when the first agent's vehicle takes its samples, which
a batched vehicle host does on one wake grid for all its vehicles. Alone in real time, an agent waits on its own
socket instead and ticks on the first fresh sample inside a window around each deadline (`Pacer.wait_for_tick`):
its vehicle (PX4, or a simvehicle of its own) keeps a clock the loop cannot know in advance.
"""
from __future__ import annotations

import logging
import math
from typing import Callable, Sequence

from gcs.runtime import HostedTag

from .batch import PendingTick, solve_many
from .deferred import DeferredWork
from .intake import HostIntake
from .outbox import SetpointOutbox
from .loop import Agent
from .pacer import Pacer

log = logging.getLogger(__name__)

AFTER_TELEMETRY_S = 0.001  # tick this long after the telemetry's phase, so this period's samples are in
SLACK_MARGIN_S = 0.001  # deferred work stops this long before the next tick (longer than an item takes)


class AgentTag(HostedTag, label="agent"):
    """In a hosting process each line an agent logs says which agent it is."""


class AgentHost:
    def __init__(self, agents: Sequence[Agent], phase_lock: bool = True) -> None:
        """`phase_lock` False: ticks on whole multiples of the period (lockstep: every agent on the same instants)."""
        if not agents:
            raise ValueError("an agent host needs at least one agent")
        self.agents = list(agents)
        self.clock = agents[0].clock
        self.pacer = Pacer(agents[0].params.dt, phase_lock=phase_lock and agents[0].pacer.phase_lock)
        # a lone agent in real time ticks on its vehicle's samples; a host (or lockstep) on its fixed grid
        self.on_samples = len(self.agents) == 1 and phase_lock
        self.deferred = DeferredWork()
        self.intake = HostIntake()  # on the grid: every agent's MAVLink input of a tick, read in one pass
        self.outbox = SetpointOutbox()  # and their setpoints, encoded in one
        for a in self.agents:  # they tick on the host's deadlines: its late and skipped ticks are theirs
            a.pacer = self.pacer
            a.report.deferred = self.deferred  # and their records and status lines wait for the host's slack

    def each(self, fn: Callable[[Agent], None]) -> None:
        """Run `fn` for every agent, its log lines tagged with its id."""
        for a in self.agents:
            AgentTag.run(a.id, fn, a)

    def run(self, stopping: Callable[[], bool], duration_s: float | None = None) -> int:
        """Tick every agent until all have landed; 0 if every vehicle landed and disarmed."""
        now = self.clock.now()
        dt = self.pacer.dt
        self.pacer.start(now if self.pacer.phase_lock or self.on_samples else math.ceil(now / dt - 1e-9) * dt)
        try:
            self._fly(stopping, None if duration_s is None else now + duration_s)
        finally:
            self.deferred.drain()  # the records of every tick flown, even when one failed
        codes = []
        self.each(lambda a: codes.append(a.finish()))
        return max(codes)

    def _fly(self, stopping: Callable[[], bool], end_at: float | None) -> None:
        last: float | None = None
        flying = list(self.agents)
        while flying:
            if self.on_samples:
                lone = flying[0]
                now = self.pacer.wait_for_tick(self.clock.now, lone.serve, lambda: lone.view.state_count)
            else:
                self.clock.sleep_until(self.pacer.next_t + AFTER_TELEMETRY_S)  # the one wait of the period
                now = self.clock.now()
            stop = stopping() or (end_at is not None and now >= end_at)
            # every agent's input, then the law for all of them at once, then every agent's output
            drained = not self.on_samples  # (alone, it has read its link while waiting for the sample)
            if drained:
                self.intake.drain(flying)

            def gather(a: Agent) -> PendingTick | None:
                return a.prepare(now, a.begin(now, last, stop), drained)

            ticks = [(a, AgentTag.run(a.id, gather, a)) for a in flying]
            pending = [(a, t) for a, t in ticks if t is not None]
            # every setpoint out (encoded together) before any estimate is published
            steered = [AgentTag.run(a.id, a.steer, t, out, self.outbox)
                       for (a, t), out in zip(pending, solve_many([t.law for _, t in pending]))]
            self.outbox.send()
            for (a, t), s in zip(pending, steered):
                AgentTag.run(a.id, a.publish, t, s)
            flying = [a for a in flying if not a.done]
            last = now
            # lock onto when the vehicle took its samples (TIMESYNC), not when this loop drained them; alone, onto
            # when they arrived (the window around the deadline waits for them)
            v = flying[0].view if flying else None
            sample = None if v is None else v.state_at if self.on_samples or v.sample_time is None else v.sample_time
            self.pacer.advance(now, sample)
            # every setpoint and estimate is out: the records and status lines, while the next tick is not near
            # (alone: all of them now, a tick's worth, before it waits for the next sample)
            if self.on_samples:
                self.deferred.run()
            else:
                self.deferred.run(self.clock.now, self.pacer.next_t + AFTER_TELEMETRY_S - SLACK_MARGIN_S)
