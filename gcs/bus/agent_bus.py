"""The agent's view of the swarm bus: its own publishers and latest-value subscriptions to its
in-neighbours (and to the leader only while b_i > 0). The graph is real: an agent subscribes to
nothing it does not use, and `set_neighbours` re-declares subscriptions when the topology changes.
"""
from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass

import zenoh

from . import keys
from .messages import AgentStatus, Estimate, LeaderState, MessageError, decode_start

log = logging.getLogger(__name__)
TOPOLOGY_QUERY_TIMEOUT_S = 1.0  # a late joiner asks the launcher this long for the current topology


@dataclass
class Fresh:
    """A latest value and the local monotonic time it was first seen."""

    value: object
    seen_at: float
    seq: int


class LatestValue:
    """One RingChannel(1) subscription: never blocks the session, keeps only the newest sample."""

    def __init__(self, session: zenoh.Session, key: str, decode) -> None:
        self.key = key
        self._decode = decode
        self._sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(1))
        self.latest: Fresh | None = None
        self.dropped = 0

    def poll(self, now: float) -> Fresh | None:
        sample = self._sub.try_recv()
        if sample is not None:
            try:
                value = self._decode(sample.payload.to_bytes())
            except (MessageError, ValueError, TypeError, OverflowError, RecursionError) as exc:  # bad input: drop
                self.dropped += 1
                log.warning("dropped malformed sample on %s: %s", self.key, exc)
            else:  # try_recv only returns samples not seen before
                self.latest = Fresh(value, now, getattr(value, "seq", 0))
        return self.latest

    def close(self) -> None:
        self._sub.undeclare()


class AgentBus:
    def __init__(self, session: zenoh.Session, swarm_id: str, agent_id: int) -> None:
        self._s, self._sid, self.agent_id = session, swarm_id, agent_id
        self._pub_est = session.declare_publisher(keys.estimate(swarm_id, agent_id))
        self._pub_status = session.declare_publisher(keys.status(swarm_id, agent_id))
        self._token = session.liveliness().declare_token(keys.alive(swarm_id, "agent", agent_id))
        self._nbrs: dict[int, LatestValue] = {}
        self._leader: LatestValue | None = None
        self._start = LatestValue(session, keys.start(swarm_id), decode_start)
        self._topology = LatestValue(session, keys.topology(swarm_id), _raw_payload)  # subscribe before get
        self._pub_ack = session.declare_publisher(keys.topology_ack(swarm_id, agent_id))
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

    def is_lost(self, agent_id: int) -> bool:
        with self._lock:
            return agent_id in self.lost_agents

    def fetch_topology(self, timeout_s: float = TOPOLOGY_QUERY_TIMEOUT_S) -> bytes | None:
        """The current topology document from whoever serves it (the launcher), or None."""
        for reply in self._s.get(keys.topology(self._sid), timeout=timeout_s):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        return None

    def topology_update(self, now: float) -> bytes | None:
        """The newest published topology document, once per new sample."""
        before = self._topology.latest
        f = self._topology.poll(now)
        return f.value if f is not None and f is not before else None  # type: ignore[return-value]

    def publish_ack(self, version: int) -> None:
        self._pub_ack.put(json.dumps({"id": self.agent_id, "version": version, "t": time.time()}).encode())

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
            self._nbrs[j] = LatestValue(self._s, keys.estimate(self._sid, j), Estimate.decode)
        if hears_leader and self._leader is None:
            self._leader = LatestValue(self._s, keys.leader(self._sid), LeaderState.decode)
        elif not hears_leader and self._leader is not None:
            self._leader.close()
            self._leader = None

    def neighbour_estimates(self, now: float) -> dict[int, Fresh | None]:
        return {j: sub.poll(now) for j, sub in self._nbrs.items()}

    def leader_state(self, now: float) -> Fresh | None:
        return self._leader.poll(now) if self._leader is not None else None

    def start_time(self, now: float) -> float | None:
        f = self._start.poll(now)
        return f.value if f is not None else None  # type: ignore[return-value]

    @property
    def dropped(self) -> int:
        subs = list(self._nbrs.values()) + ([self._leader] if self._leader else []) + [self._start]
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
        self._alive_sub.undeclare()
        if self._vehicle_token is not None:
            self._vehicle_token.undeclare()
        self._pub_ack.undeclare()
        self._token.undeclare()
        self._pub_est.undeclare()
        self._pub_status.undeclare()


def _raw_payload(payload: bytes) -> bytes:
    return payload
