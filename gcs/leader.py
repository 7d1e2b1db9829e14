"""`gcs leader`: the virtual leader (eq. 5), published at a fixed rate on the swarm bus.

Before the synchronised start it waits at p0(0) (v0 = u0 = 0); from the start time t0 (published
by the launcher once every agent is in OFFBOARD) it follows the scenario trajectory.
"""
from __future__ import annotations

import logging

from gcs.bus import keys
from gcs.bus.agent_bus import START_MAX_BYTES
from gcs.bus.latest import Latest
from gcs.bus.messages import LeaderState, StartSignal
from gcs.bus.session import open_session, session_spec_for
from gcs.lockstep import LEADER_PHASE_S, LockstepClock, member_name
from gcs.runtime import Clock, StopFlag, SystemClock, settle_heap
from gcs.scenario.model import Scenario

log = logging.getLogger(__name__)
NOT_STARTED_T = -1.0  # leader time reported before the start


def run_leader(scenario: Scenario, stop: StopFlag, clock: Clock | None = None, zenoh_mode: str | None = None,
               zenoh_connect: tuple[str, ...] = ()) -> int:
    clock = clock or SystemClock()
    traj = scenario.leader.trajectory
    dt = 1.0 / scenario.leader.rate_hz
    spec = session_spec_for(scenario.zenoh, role="leader", mode=zenoh_mode, connect=zenoh_connect)
    with open_session(spec) as session:
        if scenario.sim.lockstep:
            clock = LockstepClock(session, scenario.swarm_id, member_name("leader"), scenario.sim.epoch_s, stop.is_set)
        pub = session.declare_publisher(keys.leader(scenario.swarm_id))
        token = session.liveliness().declare_token(keys.alive(scenario.swarm_id, "leader", 0))
        start: Latest[StartSignal] = Latest(session, keys.start(scenario.swarm_id), StartSignal.decode, START_MAX_BYTES,
                                             direct=scenario.sim.lockstep)
        try:
            phase = 0.0
            if isinstance(clock, LockstepClock):
                clock.join()  # subscribed and publishing before anyone speaks
                phase = LEADER_PHASE_S
            settle_heap()
            seq, next_t, t0 = 0, clock.now() + phase, None
            log.info("leader publishing at %.0f Hz on %s", scenario.leader.rate_hz, keys.leader(scenario.swarm_id))
            while not stop.is_set():
                now = clock.now()
                started = start.latest()
                if t0 is None and started is not None:
                    t0 = started.value.t0
                    log.info("synchronised start received")
                t_wall = clock.wall()
                t_rel = t_wall - t0 if t0 is not None else NOT_STARTED_T
                p, v, u = traj.sample(t_rel)
                seq += 1
                pub.put(LeaderState(seq, t_wall, t_rel, p, v, u).encode())
                next_t += dt
                if next_t < now:
                    next_t = now + dt
                clock.sleep_until(next_t)
        finally:
            if isinstance(clock, LockstepClock):
                clock.close()
            start.close()
            token.undeclare()
            pub.undeclare()
    return 0
