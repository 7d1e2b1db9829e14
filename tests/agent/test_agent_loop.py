"""The agent loop driven in-process: a fake vehicle behind a fake link, a fake bus, a fake clock."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.agent.batch import solve
from gcs.agent.loop import Agent
from gcs.agent.offboard import Phase
from gcs.agent.reporting import Recorder
from gcs.bus.messages import Estimate
from gcs.control.formation import formation_tick
from gcs.control.frames import quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.scenario import load_scenario
from gcs.scenario.topology import TopologyDoc, apply_edit, build

from .fakes import FakeBus, FakeClock, FakeLink, FakeVehicle

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def _agent(agent_id: int = 1, airborne: bool = True):
    sc = load_scenario(CONFIG)
    clock = FakeClock()
    spec = sc.agent(agent_id)
    spawn = np.array(spec.spawn_m)
    p = spawn + np.array([0.1, -0.2, 2.9 if airborne else 0.0])
    vehicle = FakeVehicle(spawn=spawn, p=p, v=np.array([0.2, 0.0, 0.1]))
    link, bus = FakeLink(clock, vehicle), FakeBus(clock)
    agent = Agent(scenario=sc, spec=sc.agent(agent_id), link=link, bus=bus, recorder=Recorder(None, agent_id),
                  clock=clock)
    return sc, clock, vehicle, link, bus, agent


def _fly(agent: Agent, clock: FakeClock, seconds: float) -> None:
    """The paced loop body of a lone agent for a while (what a host of one does, without the landing at the end)."""
    end = clock.now() + seconds
    agent.pacer.start(clock.now())
    while clock.now() < end:
        now = agent.pacer.wait_for_tick(clock.now, agent.serve, lambda: agent.view.state_count)
        agent.tick(now, 10.0)
        agent.pacer.advance(now, agent.view.state_at)


def _engage(agent: Agent, clock: FakeClock, bus: FakeBus, vehicle: FakeVehicle) -> None:
    vehicle.landed_state = mavlink2.MAV_LANDED_STATE_IN_AIR
    bus.t0 = clock.wall()
    _fly(agent, clock, 3.5)  # prestream, arm and OFFBOARD (each confirmed by a 1 Hz heartbeat), start
    assert agent.seq.phase is Phase.FLYING and agent.engaged_wall is not None


def test_one_tick_sends_the_setpoint_the_paper_gives_for_a_known_state():
    sc, clock, vehicle, link, bus, agent = _agent(1)
    _engage(agent, clock, bus, vehicle)
    p_hat, v_hat = agent.p_hat.copy(), agent.v_hat.copy()
    nbr = Estimate(1, clock.wall(), np.array([0.3, 4.1, 3.0]), np.array([0.4, 0.0, 0.0]), np.array(sc.agent(2).offset_m))
    bus.hear(2, nbr)
    p0, v0 = np.array([0.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0])
    bus.hear_leader(p0, v0)
    sent_before = len(link.setpoints())
    agent.tick(clock.now(), 10.0)
    [sp_msg] = link.setpoints()[sent_before:]
    view = agent.view
    want_p, want_v, _, want = formation_tick(
        p=view.p, v=view.v, p_hat=p_hat, v_hat=v_hat, offset=np.array(sc.agent(1).offset_m),
        nbr_p_hat=nbr.p_hat[None], nbr_v_hat=nbr.v_hat[None], nbr_offset=nbr.offset[None], w_nbrs=np.array([1.0]),
        b=np.array(1.0), p0=p0, v0=v0, engaged=np.array(True), params=agent.params, a_hat=np.zeros(3),
        nbr_a_hat=np.zeros((1, 3)), u0=np.zeros(3))
    np.testing.assert_allclose(quat_to_euler(quat_ned_frd_to_enu_flu(np.array(sp_msg.q))), want.eta_d, atol=1e-6)
    assert sp_msg.thrust == pytest.approx(float(want.thrust), abs=1e-6)
    assert sp_msg.type_mask == 7 and sp_msg.target_system == 1
    np.testing.assert_allclose(agent.p_hat, want_p)
    np.testing.assert_allclose(bus.published[-1].p_hat, want_p)  # the estimate goes to the out-neighbours
    seqs = [m.get_seq() for m in link.sent]  # every frame leaves with the next sequence number
    assert len(seqs) > 256 and all((b - a) % 256 == 1 for a, b in zip(seqs, seqs[1:]))


def test_an_old_neighbour_estimate_enters_the_law_carried_to_the_agents_tick():
    """The tick hands the law its wall time and its compensator's limits: a 30 ms old estimate moves on by its vhat
    (delay compensation is on in square4), and the setpoint is the paper's for the carried estimate."""
    sc, clock, vehicle, link, bus, agent = _agent(1)
    _engage(agent, clock, bus, vehicle)
    p_hat, v_hat = agent.p_hat.copy(), agent.v_hat.copy()
    age = 0.03
    assert sc.control.delay_compensation.enabled and age < sc.control.delay_compensation.covered_s
    nbr = Estimate(1, clock.wall() - age, np.array([0.3, 4.1, 3.0]), np.array([0.4, -0.2, 0.0]),
                   np.array(sc.agent(2).offset_m))
    bus.hear(2, nbr)
    p0, v0 = np.array([0.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0])
    bus.hear_leader(p0, v0)
    pending = agent.prepare(clock.now(), 10.0)
    assert pending.law.now_wall == clock.wall() and pending.law.extrapolation == agent.comp.extrapolation
    law = pending.law
    want_p, _, _, want = formation_tick(
        p=law.p, v=law.v, p_hat=p_hat, v_hat=v_hat, offset=np.array(sc.agent(1).offset_m),
        nbr_p_hat=(nbr.p_hat + nbr.v_hat * age)[None], nbr_v_hat=nbr.v_hat[None], nbr_offset=nbr.offset[None],
        w_nbrs=np.array([1.0]), b=np.array(1.0), p0=law.p0, v0=law.v0, engaged=np.array(True), params=agent.params,
        lead_s=law.lead_s, a_hat=np.zeros(3), nbr_a_hat=np.zeros((1, 3)), u0=np.zeros(3))
    out = solve(law)
    np.testing.assert_allclose(out.setpoint.eta_d, want.eta_d, atol=1e-12)
    np.testing.assert_allclose(out.p_hat, want_p, atol=1e-12)
    assert not out.p_hat.flags.writeable and not out.setpoint.eta_d.flags.writeable  # the law's outputs are values


def test_a_stale_neighbour_is_left_out_of_the_observer():
    sc, clock, vehicle, link, bus, agent = _agent(2)  # agent 2 hears agent 3 only
    _engage(agent, clock, bus, vehicle)
    est = Estimate(1, clock.wall(), np.array([-4.0, 0.0, 3.0]), np.zeros(3), np.array(sc.agent(3).offset_m))
    bus.hear(3, est, age_s=sc.control.neighbour_timeout_s + 0.1)
    p_hat, v_hat = agent.p_hat.copy(), agent.v_hat.copy()
    agent.tick(clock.now(), 10.0)
    view = agent.view
    want_p, _, _, _ = formation_tick(
        p=view.p, v=view.v, p_hat=p_hat, v_hat=v_hat, offset=np.array(sc.agent(2).offset_m),
        nbr_p_hat=np.zeros((1, 3)), nbr_v_hat=np.zeros((1, 3)), nbr_offset=np.zeros((1, 3)), w_nbrs=np.zeros(1),
        b=np.array(0.0), p0=np.zeros(3), v0=np.zeros(3), engaged=np.array(True), params=agent.params,
        a_hat=np.zeros(3), nbr_a_hat=np.zeros((1, 3)), u0=np.zeros(3))
    np.testing.assert_allclose(agent.p_hat, want_p)  # weight 0: as if agent 3 were silent
    assert agent.neighbours.reported == [3] and agent.neighbours.events == 1
    bus.hear(3, est)  # fresh again
    agent.tick(clock.now(), 10.0)
    assert agent.neighbours.reported == []


def test_frozen_telemetry_stops_the_stream_and_commands_hold():
    sc, clock, vehicle, link, bus, agent = _agent(1)
    _engage(agent, clock, bus, vehicle)
    vehicle.telemetry = False
    _fly(agent, clock, 0.45)
    assert agent.seq.phase is Phase.FLYING  # not yet: 0.5 s without position
    _fly(agent, clock, 0.2)
    assert agent.seq.phase is Phase.SAFETY and "no position telemetry" in agent.seq.failure
    holds = [m for m in link.commands(mavlink2.MAV_CMD_DO_SET_MODE)
             if Px4Mode.from_set_mode(int(m.param2), int(m.param3)) is Px4Mode.HOLD]
    assert holds and vehicle.mode is Px4Mode.HOLD
    n = len(link.setpoints())
    _fly(agent, clock, 0.3)
    assert len(link.setpoints()) == n  # no setpoint stream on frozen state


def test_a_topology_change_is_applied_at_the_next_tick_boundary():
    sc, clock, vehicle, link, bus, agent = _agent(1)
    _engage(agent, clock, bus, vehicle)
    assert bus.subscribed == ({2}, True)
    doc = build(apply_edit(TopologyDoc(1, sc.topology), {"leader": [3], "link": [[1, 3, 0.5]]}), sc.ids,
                version=2, force=False)
    bus.topology = doc  # decoded on arrival by the bus (TopologyReader)
    assert agent.topo.version == 0  # nothing changes between ticks
    agent.tick(clock.now(), 10.0)
    assert agent.topo.version == 2 and bus.acks[-1] == 2
    assert agent.neighbours.weights == {2: 1.0, 3: 0.5} and agent.b_i == 0.0
    assert bus.subscribed == ({2, 3}, False)  # re-declared: the leader is no longer heard
    bus.topology = TopologyDoc(1, sc.topology)  # an older version is ignored
    agent.tick(clock.now(), 10.0)
    assert agent.topo.version == 2


def test_a_landed_vehicle_idles_until_the_synchronised_start():
    sc, clock, vehicle, link, bus, agent = _agent(1, airborne=False)
    _fly(agent, clock, 3.5)  # armed and in OFFBOARD, but no start yet
    assert agent.seq.phase is Phase.FLYING and agent.engaged_wall is None
    last = link.setpoints()[-1]
    assert last.thrust == pytest.approx(sc.control.limits.min_thrust_fraction)
