"""The agent's view of the swarm bus: its own publishers and latest-value subscriptions to its
in-neighbours (and to the leader only while b_i > 0). The graph is real: an agent subscribes to
nothing it does not use, and `set_neighbours` re-declares subscriptions when the topology changes.
"""
from __future__ import annotations

import logging
import threading
import time

from typing import Callable, TypeVar

import zenoh

from gcs.bus.link_channel import Channel, link_seed
from gcs.bus.delay_line import DelayLine
from gcs.scenario.impairments import LEADER, LinksSpec
from gcs.scenario.topology import TopologyDoc, TopologyError, TopologyReader

from . import keys
from .bounds import Bounds
from .latest import Fresh, Hold, Latest, SharedDecoding, ValidBy
from .messages import AgentStatus, Estimate, LeaderState, StartSignal, SwarmCommand, TopologyAck
from .start_messages import PreflightReport, SwarmStage

log = logging.getLogger(__name__)
T = TypeVar("T")
TOPOLOGY_QUERY_TIMEOUT_S = 1.0  # a late joiner asks the launcher this long for the current topology
CONTROL_PAYLOAD_MAX_BYTES = 256  # estimates and leader samples are ~100 bytes
START_MAX_BYTES = 256
COMMAND_MAX_BYTES = 256  # a swarm command is ~60 bytes
STAGE_MAX_BYTES = 4096  # a swarm stage lists the agents the coordinator waits for


class AgentBus:
    def __init__(self, session: zenoh.Session, swarm_id: str, agent_id: int, topology: TopologyReader, *,
                 links: LinksSpec | None = None, bounds: Bounds | None = None,
                 clock: Callable[[], float] = time.monotonic, direct: bool = True,
                 valid_by: Callable[[], float] | None = None, shared: SharedDecoding | None = None) -> None:
        """`clock`: the agent's (freshness is judged on it); `direct`: see `Latest` (on by default: an agent's
        samples are small and decoded size-checked; bench/bench_scale.py); `valid_by`: the agent's
        wall clock, by which a neighbour's estimate must be valid to be seen (lockstep, see `ValidBy`);
        `shared`: the decoders of a host's agents, one decode per estimate and leader sample for them all."""
        self._s, self._sid, self.agent_id = session, swarm_id, agent_id
        self._opts = {"clock": clock, "direct": direct}
        self._valid_by = valid_by
        self._shared = shared
        self._links = links or LinksSpec()
        self._decode_estimate = bounds.estimate if bounds is not None else Estimate.decode
        self._decode_leader = bounds.leader if bounds is not None else LeaderState.decode
        self._pub_est = session.declare_publisher(keys.estimate(swarm_id, agent_id))
        self._pub_status = session.declare_publisher(keys.status(swarm_id, agent_id))
        self._pub_ack = session.declare_publisher(keys.topology_ack(swarm_id, agent_id))
        self._pub_preflight = session.declare_publisher(keys.preflight(swarm_id, agent_id))
        self._token = session.liveliness().declare_token(keys.alive(swarm_id, "agent", agent_id))
        self._nbrs: dict[int, Latest[Estimate]] = {}
        self._leader: Latest[LeaderState] | None = None
        self._start: Latest[StartSignal] = Latest(session, keys.start(swarm_id), StartSignal.decode, START_MAX_BYTES,
                                                  **self._opts)
        self._read_topology = topology
        self._topology: Latest[TopologyDoc] = Latest(session, keys.topology(swarm_id), topology, topology.max_bytes,
                                                       **self._opts)
        self._command: Latest[SwarmCommand] = Latest(session, keys.command(swarm_id), SwarmCommand.decode,
                                                     COMMAND_MAX_BYTES, **self._opts)
        self._stage: Latest[SwarmStage] = Latest(session, keys.stage(swarm_id), SwarmStage.decode, STAGE_MAX_BYTES,
                                                 **self._opts)
        self._vehicle_token = None
        self._lock = threading.Lock()
        self.lost_agents: set[int] = set()  # liveliness tokens seen to go away
        self._alive_sub = session.liveliness().declare_subscriber(
            keys.alive_of_kind(swarm_id, "agent"), self._on_alive, history=True)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        parsed = keys.parse_alive(str(sample.key_expr))
        if parsed is None:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.lost_agents.discard(parsed[1])
            else:
                self.lost_agents.add(parsed[1])

    def lost(self) -> set[int]:
        with self._lock:
            return set(self.lost_agents)

    def fetch_topology(self, timeout_s: float = TOPOLOGY_QUERY_TIMEOUT_S) -> TopologyDoc | None:
        """The current topology document from whoever serves it (the launcher), or None."""
        for reply in self._s.get(keys.topology(self._sid), timeout=timeout_s):
            if reply.ok is None:
                continue
            try:
                return self._read_topology(reply.ok.payload.to_bytes())
            except TopologyError as exc:
                log.warning("dropped the served topology document: %s", exc)
        return None

    def topology_update(self) -> TopologyDoc | None:
        """The newest valid published topology document (decoded on arrival), once per new sample."""
        f = self._topology.take_new()
        return f.value if f is not None else None

    def command(self) -> SwarmCommand | None:
        """The newest swarm command (land, hold), once per new sample."""
        f = self._command.take_new()
        return f.value if f is not None else None

    def stage(self) -> Fresh[SwarmStage] | None:
        """The coordinator's latest word on the start (with when it arrived), None before it spoke."""
        return self._stage.latest()

    def publish_preflight(self, report: PreflightReport) -> None:
        self._pub_preflight.put(report.encode())

    def publish_ack(self, version: int) -> None:
        self._pub_ack.put(TopologyAck(version, time.time()).encode())

    def set_vehicle_alive(self, alive: bool) -> None:
        """Hold the vehicle-link liveliness token while the vehicle's heartbeat is fresh."""
        if alive and self._vehicle_token is None:
            self._vehicle_token = self._s.liveliness().declare_token(keys.alive(self._sid, "vehicle", self.agent_id))
        elif not alive and self._vehicle_token is not None:
            self._vehicle_token.undeclare()
            self._vehicle_token = None

    def set_neighbours(self, neighbour_ids: set[int], hears_leader: bool) -> None:
        """Declare subscriptions to exactly these in-neighbours (and the leader iff hears_leader)."""
        for j in set(self._nbrs) - neighbour_ids:
            self._nbrs.pop(j).close()
        for j in sorted(neighbour_ids - set(self._nbrs)):
            hold = ValidBy(self._valid_by, lambda e: e.t) if self._valid_by is not None else self._edge(j)
            key = keys.estimate(self._sid, j)
            self._nbrs[j] = Latest(self._s, key, self._decoder(key, self._decode_estimate), CONTROL_PAYLOAD_MAX_BYTES,
                                   hold=hold, **self._opts)
        if hears_leader and self._leader is None:
            key = keys.leader(self._sid)
            self._leader = Latest(self._s, key, self._decoder(key, self._decode_leader), CONTROL_PAYLOAD_MAX_BYTES,
                                  hold=self._edge(LEADER), **self._opts)
        elif not hears_leader and self._leader is not None:
            self._leader.close()
            self._leader = None

    def _decoder(self, key: str, decode: Callable[[bytes], T]) -> Callable[[bytes], T]:
        return self._shared.of(key, decode) if self._shared is not None else decode

    def _edge(self, sender: int) -> Hold | None:
        """The emulated impairment of the edge this agent hears `sender` on (None: a clean edge)."""
        imp = self._links.zenoh(self.agent_id, sender)
        if not imp.active:
            return None
        return DelayLine(Channel(imp, link_seed(self._links.seed, "zenoh", self.agent_id, sender)), self._t_rel)

    def _t_rel(self) -> float | None:
        t0 = self.start_time()
        return None if t0 is None else time.time() - t0

    def neighbour_estimates(self) -> dict[int, Fresh[Estimate] | None]:
        return {j: sub.latest() for j, sub in self._nbrs.items()}

    def leader_state(self) -> Fresh[LeaderState] | None:
        return self._leader.latest() if self._leader is not None else None

    def start_time(self) -> float | None:
        f = self._start.latest()
        return f.value.t0 if f is not None else None

    @property
    def dropped(self) -> int:
        subs: list[Latest] = [*self._nbrs.values(), self._start, self._topology, self._command, self._stage]
        if self._leader is not None:
            subs.append(self._leader)
        return sum(s.dropped for s in subs)

    def publish_estimate(self, est: Estimate) -> None:
        self._pub_est.put(est.encode())

    def publish_status(self, st: AgentStatus) -> None:
        self._pub_status.put(st.encode())

    def close(self) -> None:
        for sub in self._nbrs.values():
            sub.close()
        if self._leader is not None:
            self._leader.close()
        self._start.close()
        self._topology.close()
        self._command.close()
        self._stage.close()
        self._alive_sub.undeclare()
        if self._vehicle_token is not None:
            self._vehicle_token.undeclare()
        self._pub_ack.undeclare()
        self._pub_preflight.undeclare()
        self._token.undeclare()
        self._pub_est.undeclare()
        self._pub_status.undeclare()
