"""Several agents in one loop (`gcs agent --ids`): one wait per period for all, each its own link and bus."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from gcs.agent.host import AgentHost, AgentTag
from gcs.agent.loop import Agent
from gcs.agent.offboard import Phase
from gcs.agent.recorder import Recorder
from gcs.mavlink.px4 import mavlink2
from gcs.scenario import load_scenario

from .fakes import FakeBus, FakeClock, FakeLink, FakeVehicle

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


class CountingClock(FakeClock):
    def __init__(self) -> None:
        super().__init__()
        self.sleeps = 0

    def sleep_until(self, t: float) -> None:
        self.sleeps += t > self.t  # a wait that lets time pass
        super().sleep_until(t)


def _hosted(ids=(1, 2, 3)):
    sc = load_scenario(CONFIG)
    clock = CountingClock()
    agents, links, buses = [], [], []
    for i in ids:
        spawn = np.array(sc.agent(i).spawn_m)
        vehicle = FakeVehicle(spawn=spawn, p=spawn + np.array([0.0, 0.0, 3.0]),
                              landed_state=mavlink2.MAV_LANDED_STATE_IN_AIR)
        link, bus = FakeLink(clock, vehicle, sysid=i), FakeBus(clock)
        bus.t0 = clock.wall()
        agents.append(Agent(sc, i, link, bus, Recorder(None, i), clock))
        links.append(link)
        buses.append(bus)
    return sc, clock, agents, links, buses


def test_hosted_agents_fly_land_and_exit_on_one_wait_per_period():
    sc, clock, agents, links, buses = _hosted()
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
        assert abs(np.median(a.stats.periods_ms) - 1000 * a.params.dt) < 0.5


def test_each_hosted_agent_logs_under_its_own_id(caplog):
    sc, clock, agents, links, buses = _hosted((2, 4))
    tag = AgentTag()
    caplog.handler.addFilter(tag)
    try:
        with caplog.at_level(logging.INFO):
            AgentHost(agents).run(lambda: clock.now() > 1003.0)
    finally:
        caplog.handler.removeFilter(tag)
    engaged = [r.getMessage() for r in caplog.records if "formation control engaged" in r.getMessage()]
    assert sorted(m.split(":")[0] for m in engaged) == ["agent 2", "agent 4"]


class StallingClock(FakeClock):
    """A machine too busy for a moment: the wait after `at_sleep` waits ends `stall_s` late."""

    def __init__(self, at_sleep: int, stall_s: float) -> None:
        super().__init__()
        self.sleeps, self.at_sleep, self.stall_s = 0, at_sleep, stall_s

    def sleep_until(self, t: float) -> None:
        self.sleeps += 1
        super().sleep_until(t + (self.stall_s if self.sleeps == self.at_sleep else 0.0))


def test_a_host_that_falls_behind_skips_ticks_and_every_agent_reports_them(caplog):
    sc, _, agents, links, buses = _hosted()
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
        "the loop is 71 ms past its next deadline (the machine is too busy): 8 ticks skipped"]  # 81 ms late - 10
