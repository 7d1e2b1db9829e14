"""`gcs relay`: the emulated MAVLink links of `gcs up`. One process, one UDP relay per agent, between the
vehicle and its agent, applying each direction's impairment (`gcs.bus.link_channel`) for real:

  vehicle (binds 14580+i, sends to 14540+i) <-> relay [binds 14540+i | binds an ephemeral port] <->
  agent (udpin on relay_base_port + i, replies to whoever sent the last valid frame: the relay)

Blackouts count from the synchronised start, which the relay hears on the bus. Every datagram is
forwarded whole (or lost, duplicated, delayed, reordered); the relay never parses MAVLink. Per-link
counts go to relay.json in the run directory.
"""
from __future__ import annotations

import heapq
import json
import logging
import select
import socket
import time
from dataclasses import dataclass
from pathlib import Path

from gcs.bus import keys
from gcs.bus.agent_bus import START_MAX_BYTES
from gcs.bus.latest import Latest
from gcs.bus.messages import StartSignal
from gcs.bus.session import open_session, session_spec_for
from gcs.errors import InputError
from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario

from gcs.bus.link_channel import Channel, link_seed

log = logging.getLogger(__name__)
MAX_WAIT_S = 0.05  # the longest select: the stop flag and the start key are checked this often
READS_PER_SOCKET = 256
DATAGRAM_BYTES = 65535


@dataclass(frozen=True)
class RelayPorts:
    agent_id: int
    vehicle: tuple[str, int]  # where the vehicle listens (uplink goes there)
    vehicle_side: tuple[str, int]  # the relay binds this: the vehicle's fixed remote port
    agent: tuple[str, int]  # where the agent listens (downlink goes there)


def relay_ports(scenario: Scenario) -> list[RelayPorts]:
    m = scenario.mavlink
    out = []
    for a in scenario.agents:
        ep = scenario.endpoints(a.id)
        out.append(RelayPorts(a.id, (m.host, ep.vehicle_port), (m.host, ep.gcs_port),
                              (m.host, m.relay_base_port + ep.instance)))
    return out


def agent_connection(ports: RelayPorts) -> str:
    """The agent's endpoint behind the relay (a scenario override the launcher passes to the agent)."""
    return f"udpin:{ports.agent[0]}:{ports.agent[1]}"


class _Path:
    """One agent's relay: two sockets and a channel per direction."""

    def __init__(self, scenario: Scenario, ports: RelayPorts) -> None:
        imp = scenario.links.mavlink(ports.agent_id)
        seed = scenario.links.seed
        self.ports = ports
        self.up = Channel(imp.up, link_seed(seed, "mavlink", ports.agent_id, "up"))
        self.down = Channel(imp.down, link_seed(seed, "mavlink", ports.agent_id, "down"))
        self.v_sock = _bind(ports.vehicle_side)
        try:
            self.a_sock = _bind((ports.agent[0], 0))
        except InputError:
            self.v_sock.close()
            raise

    def close(self) -> None:
        self.v_sock.close()
        self.a_sock.close()


def _bind(addr: tuple[str, int]) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind(addr)
    except OSError as exc:
        s.close()
        raise InputError(f"relay: cannot bind UDP {addr[0]}:{addr[1]}: {exc.strerror} (another swarm on these ports? "
                         "move them with mavlink.gcs_base_port / mavlink.relay_base_port)") from exc
    s.setblocking(False)
    return s


class Relay:
    def __init__(self, scenario: Scenario, clock=time.monotonic, wall=time.time) -> None:
        self.clock, self.wall = clock, wall
        self.paths: list[_Path] = []
        try:
            for ports in relay_ports(scenario):
                self.paths.append(_Path(scenario, ports))
        except InputError:
            self.close()
            raise
        self._by_sock = {}
        for p in self.paths:
            self._by_sock[p.v_sock] = (p, p.down, p.a_sock, p.ports.agent)  # from the vehicle, on to the agent
            self._by_sock[p.a_sock] = (p, p.up, p.v_sock, p.ports.vehicle)  # from the agent, on to the vehicle
        self._queue: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._n = 0
        self.t0: float | None = None
        self.forward_errors = 0

    def t_rel(self) -> float | None:
        return None if self.t0 is None else self.wall() - self.t0

    def _receive(self, sock: socket.socket, now: float) -> None:
        _, channel, out, dest = self._by_sock[sock]
        for _ in range(READS_PER_SOCKET):
            try:
                data = sock.recv(DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP unreachable from a peer not up yet
                continue
            for t in channel.fates(now, self.t_rel()):
                self._n += 1
                heapq.heappush(self._queue, (t, self._n, out, data, dest))

    def _deliver(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, sock, data, dest = heapq.heappop(self._queue)
            try:
                sock.sendto(data, dest)
            except OSError:
                self.forward_errors += 1

    def step(self, timeout_s: float) -> None:
        """Forward what is due, then wait (at most timeout_s, or until the next delivery) for input."""
        now = self.clock()
        self._deliver(now)
        wait = timeout_s if not self._queue else min(timeout_s, max(0.0, self._queue[0][0] - now))
        ready, _, _ = select.select(list(self._by_sock), [], [], wait)
        now = self.clock()
        for sock in ready:
            self._receive(sock, now)
        self._deliver(now)

    def stats(self) -> dict:
        return {str(p.ports.agent_id): {"up": p.up.stats.as_dict(), "down": p.down.stats.as_dict()}
                for p in self.paths} | {"forward_errors": self.forward_errors}

    def close(self) -> None:
        for p in self.paths:
            p.close()


def run_relay(scenario: Scenario, stop: StopFlag, run_dir: Path | None) -> int:
    relay = Relay(scenario)
    log.info("relaying %d MAVLink links: %s", len(relay.paths), "; ".join(scenario.links.describe(scenario.ids)))
    try:
        with open_session(session_spec_for(scenario.zenoh, role="relay")) as session:
            start: Latest[StartSignal] = Latest(session, keys.start(scenario.swarm_id), StartSignal.decode, START_MAX_BYTES)
            try:
                while not stop.is_set():
                    started = start.latest()
                    if relay.t0 is None and started is not None:
                        relay.t0 = started.value.t0
                    relay.step(MAX_WAIT_S)
            finally:
                start.close()
    finally:
        relay.close()
        if run_dir is not None:
            (run_dir / "relay.json").write_text(json.dumps(relay.stats(), indent=2))
    return 0
