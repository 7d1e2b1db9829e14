"""Several agents in one loop (`gcs agent --ids`): one wait per period for all, each its own link and bus."""
from __future__ import annotations

import logging

import numpy as np

from gcs.agent.host import AgentHost, AgentTag
from gcs.agent.offboard import Phase

from .fakes import StallingClock, hosted


def test_hosted_agents_fly_land_and_exit_on_one_wait_per_period():
    sc, clock, agents, links, buses = hosted()
    host = AgentHost(agents)
    start = clock.now()
    code = host.run(lambda: False, duration_s=5.0)
    assert code == 0 and all(a.seq.phase is Phase.DONE for a in agents)
    periods = (clock.now() - start) / agents[0].params.dt
    assert clock.sleeps <= periods + 2  # one wait per control period for the whole host
    for a, link, bus in zip(agents, links, buses):
        assert a.engaged_wall is not None  # each reached the synchronised start on its own link
        assert len(link.setpoints()) > 300 and all(m.target_system == a.id for m in link.setpoints())
        assert bus.published and bus.statuses[-1].phase == "done"
        assert abs(np.median(a.report.stats.periods_ms) - 1000 * a.params.dt) < 0.5


def test_each_hosted_agent_logs_under_its_own_id(caplog):
    sc, clock, agents, links, buses = hosted((2, 4), past_gate=True)
    tag = AgentTag()
    caplog.handler.addFilter(tag)
    try:
        with caplog.at_level(logging.INFO):
            AgentHost(agents).run(lambda: clock.now() > 1003.0)
    finally:
        caplog.handler.removeFilter(tag)
    engaged = [r.getMessage() for r in caplog.records if "formation control engaged" in r.getMessage()]
    assert sorted(m.split(":")[0] for m in engaged) == ["agent 2", "agent 4"]


def test_a_host_that_falls_behind_skips_ticks_and_every_agent_reports_them(caplog):
    sc, _, agents, links, buses = hosted()
    clock = StallingClock(at_sleep=150, stall_s=0.08)  # 80 ms late once: eight deadlines behind
    for a, link, bus in zip(agents, links, buses):
        a.clock = link.clock = bus.clock = clock
    host = AgentHost(agents)
    with caplog.at_level(logging.WARNING, logger="gcs.agent.pacer"):
        assert host.run(lambda: False, duration_s=3.0) == 0
    facts = [a.facts() for a in agents]
    assert {f["late_ticks"] for f in facts} == {1}
    assert {f["skipped_ticks"] for f in facts} == {8}  # the deadlines inside the stall, none after it
    assert [r.getMessage() for r in caplog.records if "ticks skipped" in r.getMessage()] == [
        "this agent's loop did not run for 71 ms past its deadline, by its own clock (the process was paused, or "
        "starved of CPU): 8 ticks skipped"]  # 81 ms late - 10


def test_a_lone_agent_is_a_host_of_one_ticking_on_its_vehicles_samples():
    """One loop for 1..N agents: alone (real time) it ticks on the first fresh sample of each window and lands."""
    sc, clock, agents, links, buses = hosted((3,))
    host = AgentHost(agents)
    assert host.on_samples and not AgentHost(agents, phase_lock=False).on_samples  # lockstep: the fixed grid
    host = AgentHost(agents)
    code = host.run(lambda: False, duration_s=5.0)
    a = agents[0]
    assert code == 0 and a.seq.phase is Phase.DONE and a.engaged_wall is not None
    assert len(links[0].setpoints()) > 300 and buses[0].statuses[-1].phase == "done"
    assert abs(np.median(a.report.stats.periods_ms) - 1000 * a.params.dt) < 0.5
    periods = 5.0 / a.params.dt
    assert getattr(links[0], "waits", 0) > periods  # it waited on its own socket for the samples, tick by tick
