"""Deferred work: a tick's records and status line wait for the slack before the next deadline, in order,
nothing lost; a host runs them only once every agent's setpoint and estimate are out."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from gcs.agent.deferred import DeferredWork
from gcs.agent.host import AgentHost, AgentTag
from gcs.agent.recorder import Recorder

from .fakes import FakeClock
from .test_agent_host import StallingClock, _hosted


class TickingClock:
    """Each reading moves time on by `step` (a machine where every item takes that long)."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_items_run_in_order_all_of_them_or_while_there_is_time():
    done: list[int] = []
    work = DeferredWork()
    for k in range(10):
        work.add(done.append, k)
    assert len(work) == 10 and done == []
    assert work.run(TickingClock(1.0), until=3.5) == 3  # now() reads 1, 2, 3, then 4 is past
    assert done == [0, 1, 2] and len(work) == 7
    assert work.run() == 7 and done == list(range(10)) and len(work) == 0


def test_a_full_queue_runs_its_oldest_item_at_once():
    done: list[int] = []
    work = DeferredWork(max_pending=3)
    for k in range(5):
        work.add(done.append, k)
    assert done == [0, 1] and len(work) == 3 and work.backlogged == 2
    with pytest.raises(ValueError):
        DeferredWork(max_pending=0)


def test_an_item_runs_in_the_context_it_was_added_in(caplog):
    """A hosted agent's deferred log lines keep its tag."""
    log = logging.getLogger("test.deferred")
    work = DeferredWork()
    AgentTag.run(7, work.add, log.warning, "late line")
    tag = AgentTag()
    caplog.handler.addFilter(tag)
    try:
        with caplog.at_level(logging.WARNING, logger="test.deferred"):
            work.run()
    finally:
        caplog.handler.removeFilter(tag)
    assert [r.getMessage() for r in caplog.records] == ["agent 7: late line"]


class SpyRecorder(Recorder):
    def __init__(self, agent_id: int, clock, events: list) -> None:
        super().__init__(None, agent_id)
        self.clock, self.events, self.rows = clock, events, []

    def row(self, row) -> None:
        self.events.append(("row", self._id))
        self.rows.append((self.clock.now(), row.t_wall - self.clock.wall_offset))


def _spied(agents, clock, links, events):
    for a, link in zip(agents, links):
        a.rec = SpyRecorder(a.id, clock, events)
        send = link.send

        def spy(msg, send=send, i=a.id):
            if msg.get_type() == "SET_ATTITUDE_TARGET":
                events.append(("setpoint", i))
            send(msg)
        link.send = spy


def test_a_host_writes_its_records_after_every_agents_setpoint_and_loses_none():
    sc, clock, agents, links, buses = _hosted()
    events: list = []
    _spied(agents, clock, links, events)
    host = AgentHost(agents)
    assert host.run(lambda: False, duration_s=3.0) == 0
    # in each tick the three setpoints go out before the first of the three rows is written
    first_row = next(k for k, e in enumerate(events) if e[0] == "row")
    assert [e[0] for e in events[first_row - 3:first_row + 3]] == ["setpoint"] * 3 + ["row"] * 3
    for a in agents:
        ticks = len(a.stats.periods_ms) + 1
        assert len(a.rec.rows) == ticks  # one row per tick, every one written by the end
    assert len(host.later) == 0


def test_a_host_behind_its_deadlines_postpones_the_records_to_its_slack():
    sc, _, agents, links, buses = _hosted()
    clock = StallingClock(at_sleep=150, stall_s=0.03)  # 30 ms late once: three deadlines behind, no skip
    for a, link, bus in zip(agents, links, buses):
        a.clock = link.clock = bus.clock = clock
    events: list = []
    _spied(agents, clock, links, events)
    host = AgentHost(agents)
    assert host.run(lambda: False, duration_s=3.0) == 0
    runs, run = [], 0  # setpoints sent in a row, with no record written between them
    for kind, _ in events:
        run = run + 1 if kind == "setpoint" else 0
        runs.append(run)
    assert max(runs) >= 3 * 3  # the ticks run while behind sent their setpoints; their rows waited
    assert np.median([r for r, (kind, _) in zip(runs, events) if kind == "setpoint"]) <= 3
    for a in agents:
        assert len(a.rec.rows) == len(a.stats.periods_ms) + 1  # none lost
        assert a.facts()["skipped_ticks"] == 0


def test_an_agent_alone_writes_its_record_at_the_end_of_its_tick():
    sc, clock, agents, links, buses = _hosted((1,))
    events: list = []
    _spied(agents, clock, links, events)
    a = agents[0]
    for _ in range(300):
        a.tick(clock.now(), 10.0)
        assert len(a.later) == 0
        clock.sleep_until(clock.now() + a.params.dt)
    assert isinstance(clock, FakeClock) and len(a.rec.rows) > 100
