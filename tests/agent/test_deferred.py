"""Deferred work: a tick's records and status line wait for the slack before the next deadline, in order,
nothing lost; a host runs them only once every agent's setpoint and estimate are out."""
from __future__ import annotations

import itertools
import logging

import numpy as np
import pytest

from gcs.agent.deferred import DeferredWork
from gcs.agent.host import AgentHost, AgentTag
from gcs.agent.reporting import Recorder
from gcs.agent.reporting import STATUS_EVERY_TICKS
from gcs.mavlink.px4 import mavlink2

from .fakes import StallingClock, hosted


class TickingClock:
    """Each reading moves time on by `step` (a machine where every item takes that long)."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


def test_items_run_in_order_all_of_them_or_those_that_start_in_time():
    done: list[int] = []
    work = DeferredWork()
    for k in range(10):
        work.add(done.append, k)
    assert len(work) == 10 and done == []
    assert work.run(TickingClock(1.0), until=3.5) == 3  # now() reads 1, 2, 3, then 4 is past
    assert done == [0, 1, 2] and len(work) == 7
    assert work.run() == 7 and done == list(range(10)) and len(work) == 0
    with pytest.raises(ValueError):
        work.run(until=1.0)
    with pytest.raises(ValueError):
        DeferredWork(max_pending=0)


def test_beyond_max_pending_the_oldest_items_run_even_without_slack():
    done: list[int] = []
    work = DeferredWork(max_pending=3)
    for k in range(5):
        work.add(done.append, k)
    assert done == []  # adding never runs anything (a tick's setpoints come first)
    assert work.run(TickingClock(1.0), until=0.5) == 2  # no slack: only the two beyond the bound
    assert done == [0, 1] and len(work) == 3 and work.backlogged == 2


def test_drain_runs_every_item_and_logs_the_ones_that_fail(caplog):
    done: list[int] = []
    work = DeferredWork()
    work.add(done.append, 1)
    work.add(lambda: 1 / 0)
    work.add(done.append, 2)
    with caplog.at_level(logging.ERROR, logger="gcs.agent.deferred"):
        assert work.drain() == 3
    assert done == [1, 2] and len(work) == 0
    assert [r.getMessage() for r in caplog.records] == ["a deferred record or status line failed"]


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
    def __init__(self, agent_id: int, events: list, fail_at: int | None = None) -> None:
        super().__init__(None, agent_id)
        self.events, self.rows, self.fail_at = events, [], fail_at

    def row(self, row) -> None:
        if len(self.rows) == self.fail_at:
            self.fail_at = None
            raise OSError("disk full")
        self.events.append(("row", self._id))
        self.rows.append(row)


def _spied(agents, links, events, fail_at: int | None = None):
    for a, link in zip(agents, links):
        a.report.rec = SpyRecorder(a.id, events, fail_at if a.id == agents[0].id else None)
        send_frame = link.send_frame  # every frame the link sends (a message encoded, or a host's outbox's)

        def spy(frame, send_frame=send_frame, i=a.id):
            if frame[7] | frame[8] << 8 | frame[9] << 16 == mavlink2.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET:
                events.append(("setpoint", i))
            send_frame(frame)
        link.send_frame = spy


def _runs(events: list) -> list[tuple[str, int]]:
    """(kind, how many in a row)."""
    return [(kind, len(list(g))) for kind, g in itertools.groupby(e[0] for e in events)]


def test_a_host_writes_each_ticks_records_after_all_its_setpoints_and_loses_none():
    sc, clock, agents, links, buses = hosted(past_gate=True)
    events: list = []
    _spied(agents, links, events)
    host = AgentHost(agents)
    assert host.run(lambda: False, duration_s=3.0) == 0
    runs = _runs(events)
    streaming = [k for k, (kind, _) in enumerate(runs) if kind == "setpoint"]
    assert len(streaming) > 250
    for k in streaming:  # every tick: its three setpoints, then its three rows (the last: then landed ticks')
        assert runs[k] == ("setpoint", 3) and runs[k + 1][0] == "row"
        assert runs[k + 1][1] == 3 or k == streaming[-1]
    for a in agents:
        assert len(a.report.rec.rows) == len(a.report.stats.periods_ms) + 1  # one row per tick, every one written
    assert len(host.deferred) == 0


def test_a_host_behind_its_deadlines_postpones_the_records_to_its_slack():
    sc, _, agents, links, buses = hosted(past_gate=True)
    clock = StallingClock(at_sleep=150, stall_s=0.03)  # 30 ms late once: three deadlines behind, no skip
    for a, link, bus in zip(agents, links, buses):
        a.clock = link.clock = bus.clock = clock
    events: list = []
    _spied(agents, links, events)
    host = AgentHost(agents)
    assert host.run(lambda: False, duration_s=3.0) == 0
    setpoint_runs = [n for kind, n in _runs(events) if kind == "setpoint"]
    assert max(setpoint_runs) >= 3 * 3  # the ticks run while behind sent their setpoints; their rows waited
    assert np.median(setpoint_runs) == 3
    for a in agents:
        assert len(a.report.rec.rows) == len(a.report.stats.periods_ms) + 1  # none lost
        assert a.facts()["skipped_ticks"] == 0


def test_status_lines_report_a_completed_tick_every_tenth_tick_in_turns():
    sc, clock, agents, links, buses = hosted(past_gate=True)
    _spied(agents, links, [])
    AgentHost(agents).run(lambda: False, duration_s=3.0)
    ticks_at = {a.id: {r.t_wall for r in a.report.rec.rows} for a in agents}
    phases = set()
    for a, bus in zip(agents, buses):
        flying = bus.statuses[:-1]  # the last is finish()'s
        assert len(flying) > 25
        assert all(st.t in ticks_at[a.id] for st in flying)  # each the state of one completed tick
        assert {b.seq - s.seq for s, b in zip(flying, flying[1:])} == {STATUS_EVERY_TICKS}
        phases.add((flying[0].seq + a.id) % STATUS_EVERY_TICKS)
    assert phases == {0}  # seq + id on the cadence: three agents, three different ticks


def test_a_tick_that_fails_still_leaves_every_queued_record_written():
    sc, clock, agents, links, buses = hosted(past_gate=True)
    events: list = []
    _spied(agents, links, events, fail_at=120)  # agent 1's 121st record fails: the host stops there
    host = AgentHost(agents)
    with pytest.raises(OSError, match="disk full"):
        host.run(lambda: False, duration_s=3.0)
    assert len(host.deferred) == 0
    rows = {a.id: len(a.report.rec.rows) for a in agents}
    assert rows[1] == 120 and rows[2] == rows[3] == 121  # that tick's rows of agents 2 and 3 were drained


def test_an_agent_alone_writes_its_record_at_the_end_of_its_tick():
    sc, clock, agents, links, buses = hosted((1,), past_gate=True)
    _spied(agents, links, [])
    a = agents[0]
    for k in range(300):
        a.tick(clock.now(), 10.0)
        assert len(a.report.deferred) == 0 and len(a.report.rec.rows) == k + 1
        clock.sleep_until(clock.now() + a.params.dt)


def test_one_status_line_waits_at_a_time_and_reports_the_latest_tick():
    """A backlog never bursts copies of one status: a status line still waiting is not queued again."""
    sc, clock, agents, links, buses = hosted((1,), past_gate=True)
    a, bus = agents[0], buses[0]
    _spied(agents, links, [])
    for k in range(3):  # three status ticks while the slack never comes
        a.tx_seq = STATUS_EVERY_TICKS * (k + 1) - a.id
        a.report.after_tick(tick_number=a.tx_seq, t_wall=clock.wall() + k, gain_scale=1.0 - 0.1 * k, row=object())
    assert len(a.report.deferred) == 1 + 3  # one status line and three rows
    a.report.deferred.run()
    [st] = bus.statuses
    assert st.t == clock.wall() + 2 and st.gain_scale == pytest.approx(0.8) and not a.report.queued
