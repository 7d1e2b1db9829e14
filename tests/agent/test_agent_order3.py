"""The agent with the order-3 observer and feed-forward: the leader's u0 and the neighbours' ahat enter the same
`formation_tick` the simulator runs, and the estimate it publishes carries ahat."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.agent.loop import Agent
from gcs.agent.reporting import Recorder
from gcs.bus.latest import Fresh
from gcs.bus.messages import Estimate, LeaderState
from gcs.control.formation import formation_tick
from gcs.control.frames import quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.scenario import load_scenario

from .fakes import FakeBus, FakeClock, FakeLink, FakeVehicle
from .test_agent_loop import _engage

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


@pytest.mark.parametrize("order", [2, 3])
def test_leader_acceleration_and_neighbour_ahat_drive_the_tick_and_ahat_is_published(order):
    sc = load_scenario(CONFIG, [f"control.observer.order={order}", "control.position_gains.feedforward=true"])
    clock = FakeClock()
    spawn = np.array(sc.agent(1).spawn_m)
    vehicle = FakeVehicle(spawn=spawn, p=spawn + np.array([0.1, -0.2, 2.9]), v=np.array([0.2, 0.0, 0.1]))
    link, bus = FakeLink(clock, vehicle), FakeBus(clock)
    agent = Agent(scenario=sc, spec=sc.agent(1), link=link, bus=bus, recorder=Recorder(None, 1), clock=clock)
    assert agent.params.observer_order == order and agent.params.feedforward
    _engage(agent, clock, bus, vehicle)
    p_hat, v_hat, a_hat = agent.p_hat.copy(), agent.v_hat.copy(), agent.a_hat.copy()
    nbr = Estimate(1, clock.wall(), np.array([0.3, 4.1, 3.0]), np.array([0.4, 0.0, 0.0]), np.array(sc.agent(2).offset_m),
                   np.array([0.0, -0.25, 0.0]))
    bus.hear(2, nbr)
    p0, v0, u0 = np.array([0.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, -0.25, 0.0])
    bus.leader = Fresh(LeaderState(1, clock.wall(), 0.0, p0, v0, u0), clock.now(), 1)
    sent_before = len(link.setpoints())
    agent.tick(clock.now(), 10.0)
    [sp_msg] = link.setpoints()[sent_before:]
    view = agent.view
    want_p, want_v, want_a, want = formation_tick(
        p=view.p, v=view.v, p_hat=p_hat, v_hat=v_hat, offset=np.array(sc.agent(1).offset_m),
        nbr_p_hat=nbr.p_hat[None], nbr_v_hat=nbr.v_hat[None], nbr_offset=nbr.offset[None], w_nbrs=np.array([1.0]),
        b=np.array(1.0), p0=p0, v0=v0, engaged=np.array(True), params=agent.params, a_hat=a_hat,
        nbr_a_hat=nbr.a_hat[None], u0=u0)
    np.testing.assert_allclose(quat_to_euler(quat_ned_frd_to_enu_flu(np.array(sp_msg.q))), want.eta_d, atol=1e-6)
    np.testing.assert_allclose(agent.a_hat, want_a)
    published = Estimate.decode(bus.published[-1].encode())  # through the binary layout
    np.testing.assert_allclose(published.a_hat, want_a)
    np.testing.assert_allclose(published.p_hat, want_p)
    if order == 3:  # pinned agent 1 pulls ahat towards u0 and its neighbour's ahat: -k3 [(a - a_2) + (a - u0)]
        np.testing.assert_allclose(want_a, a_hat - agent.params.dt * 30.0 * (2 * a_hat - nbr.a_hat - u0))
        assert np.linalg.norm(want_a) > 0
    else:
        np.testing.assert_array_equal(published.a_hat, 0.0)
