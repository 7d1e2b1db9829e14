"""`gcs agent`: the process of one agent or of several. Opens their MAVLink links and one Zenoh session (always
closed), builds the loop (`AgentHost`) from its parts and runs it; the vehicles land on SIGTERM / SIGINT."""
from __future__ import annotations

import logging
from contextlib import ExitStack
from pathlib import Path

from gcs.bus.agent_bus import AgentBus
from gcs.bus.bounds import bounds_for
from gcs.bus.latest import SharedDecoding
from gcs.bus.session import open_session, session_spec_for
from gcs.mavlink.codec import MavCodec
from gcs.mavlink.endpoint import Endpoint, parse_endpoint
from gcs.mavlink.link import MavlinkLink, TlogWriter
from gcs.mavlink.px4 import GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER
from gcs.mavlink.signing import load_key, new_signing
from gcs.mavlink.transport import open_transport
from gcs.lockstep import LockstepClock, member_name
from gcs.runtime import Clock, StopFlag, SystemClock, settle_heap
from gcs.scenario.model import AgentSpec, Scenario, ScenarioError
from gcs.scenario.topology import TopologyReader

from .host import AgentHost, AgentTag
from .loop import Agent
from .reporting import Recorder
from .startup import connect, connect_all

log = logging.getLogger(__name__)

DEPART_AFTER_PERIODS = 0.5  # lockstep: a finished host departs half a period after its last tick


def open_vehicle_link(scenario: Scenario, spec: AgentSpec, run_dir: Path | None) -> MavlinkLink:
    """The agent's MAVLink endpoint: the scenario's connection string, or PX4 SITL's ports."""
    m = scenario.mavlink
    agent_id = spec.id
    ep = scenario.endpoints(agent_id)
    endpoint = parse_endpoint(spec.link.connection) if spec.link.connection else Endpoint("udpin", m.host, ep.gcs_port)
    default_remote = None if spec.link.connection else (m.host, ep.vehicle_port)
    signing = new_signing(load_key(m.signing), GCS_SYSTEM_ID, SystemClock().wall()) if m.signing.enabled else None
    transport = open_transport(endpoint, default_remote)
    codec = MavCodec(GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER, stream=not transport.datagram, signing=signing)
    tlog = TlogWriter(run_dir / f"agent_{agent_id}.tlog") if run_dir is not None else None
    return MavlinkLink(transport, codec, target_system=spec.link.target_system or ep.system_id,
                       target_component=spec.link.target_component, tlog=tlog)


def run_agents(scenario: Scenario, ids: tuple[int, ...], run_dir: Path | None, stop: StopFlag,
               duration_s: float | None = None, zenoh_mode: str | None = None,
               zenoh_connect: tuple[str, ...] = ()) -> int:
    """The agents `ids` in this process (`AgentHost`; one alone is a host of one): one Zenoh session, a link and a
    bus of its own each."""
    z = scenario.zenoh
    if len(ids) > 1 and (z.credentials_file or z.tls_cert):
        raise ScenarioError(f"{scenario.source}: zenoh: gcs agent --ids hosts agents {list(ids)} on one Zenoh "
                            "session, which logs in once; with zenoh.credentials_file or zenoh.tls_cert (one login "
                            "or certificate per agent) run one agent per process (gcs agent --id)")
    specs = [scenario.agent(i) for i in ids]  # each agent's resolved section, looked up once and passed on
    session_spec = session_spec_for(z, role=f"agent{ids[0]}", mode=zenoh_mode,
                                    connect=zenoh_connect or specs[0].zenoh_connect)
    with AgentTag.installed(len(ids) > 1), ExitStack() as stack:
        session = stack.enter_context(open_session(session_spec))
        clock: Clock = SystemClock()
        if scenario.sim.lockstep:  # the swarm's simulated clock: this process is one member of the lockstep
            lockstep = LockstepClock(session, scenario.swarm_id, member_name("agent", ids), scenario.sim.epoch_s,
                                     stop.is_set)
            stack.callback(lockstep.close)
            clock = lockstep
        topology = TopologyReader(scenario.ids, 1.0 / scenario.control.rate_hz, scenario.control.observer,
                                  scenario.control.observer_order)
        agents = []
        # one decode per sample for the whole host (alone, nothing to share)
        bounds, shared = bounds_for(scenario), SharedDecoding() if len(ids) > 1 else None
        for spec in specs:
            i = spec.id
            link = stack.enter_context(open_vehicle_link(scenario, spec, run_dir))
            bus = AgentBus(session, scenario.swarm_id, i, topology, links=scenario.links, bounds=bounds,
                           clock=clock.now, valid_by=clock.wall if scenario.sim.lockstep else None, shared=shared)
            stack.callback(bus.close)
            recorder = Recorder(run_dir, i)
            stack.callback(recorder.close)
            agent = Agent(scenario=scenario, spec=spec, link=link, bus=bus, recorder=recorder, clock=clock)
            stack.callback(lambda a=agent, r=recorder: r.facts(a.facts()))
            agents.append(agent)
        host = AgentHost(agents, phase_lock=not scenario.sim.lockstep)
        current = agents[0].bus.fetch_topology()  # a late joiner takes the current version
        host.each(lambda a: a.offer_topology(current))
        if isinstance(clock, LockstepClock):
            clock.join()  # every link bound and every subscription declared before anyone speaks
        if host.on_samples:  # alone in real time: on its own socket, as its loop waits
            connect(agents[0], stop.is_set, agents[0].link.transport.description)
        else:
            connect_all(agents, stop.is_set, [a.link.transport.description for a in agents])
            log.info("hosting agents %s in one process", list(ids))
        settle_heap()
        code = host.run(stop.is_set, duration_s)
        if isinstance(clock, LockstepClock):
            # leave between the swarm's ticks: agents of other processes tick at the instant this one
            # finished, and must not see its tokens go away on one run and not on the next
            clock.sleep_until(clock.now() + DEPART_AFTER_PERIODS * agents[0].params.dt)
        return code
