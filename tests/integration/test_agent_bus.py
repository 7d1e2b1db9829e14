"""The graph is enforced by the transport: an agent's session only receives its in-neighbours."""
from __future__ import annotations

import socket
import struct
import time

import numpy as np

from gcs.bus import keys
from gcs.bus.agent_bus import AgentBus
from gcs.bus.bounds import Bounds
from gcs.bus.latest import SharedDecoding
from gcs.bus.messages import Estimate
from gcs.bus.session import SessionSpec, open_session
from gcs.scenario.topology import TopologyReader


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(pred, timeout=3.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_agent_receives_only_from_its_in_neighbours_and_follows_changes():
    port = _port()
    hub = SessionSpec(listen=(f"tcp/127.0.0.1:{port}",))
    peer = SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{port}",))
    with open_session(hub) as s_pub, open_session(peer) as s_agent:
        pubs = {j: s_pub.declare_publisher(keys.estimate("t", j)) for j in (2, 3)}
        bus = AgentBus(s_agent, "t", 1, TopologyReader((1, 2, 3)))
        bus.set_neighbours({2}, hears_leader=False)
        try:
            def send(seq):
                for j, pub in pubs.items():
                    pub.put(Estimate(seq, time.time(), np.full(3, float(j)), np.zeros(3), np.zeros(3)).encode())

            seq = 0

            def heard(j):
                nonlocal seq
                seq += 1
                send(seq)
                return bus.neighbour_estimates().get(j) is not None

            assert _wait(lambda: heard(2))
            assert set(bus.neighbour_estimates()) == {2}  # no subscription to 3: never delivered
            bus.set_neighbours({3}, hears_leader=False)
            assert _wait(lambda: heard(3))
            got = bus.neighbour_estimates()
            assert set(got) == {3} and got[3].value.p_hat[0] == 3.0  # the sender is the key, not a field
            assert bus.leader_state() is None
        finally:
            bus.close()
            for pub in pubs.values():
                pub.undeclare()


def test_malformed_estimate_is_dropped_and_counted():
    port = _port()
    with open_session(SessionSpec(listen=(f"tcp/127.0.0.1:{port}",))) as s_pub, \
            open_session(SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{port}",))) as s_agent:
        bus = AgentBus(s_agent, "t", 1, TopologyReader((1, 2, 3)))
        bus.set_neighbours({2}, hears_leader=False)
        try:
            good = Estimate(1, 1.0, np.ones(3), np.zeros(3), np.zeros(3)).encode()
            huge = bytearray(good)
            huge[16:24] = struct.pack("<d", 1e308)  # a finite number no estimate can be
            bad = [b'{"id": 2, "p_hat": "nope"}', good[:-1], good + b"\0", b"[" * 100_000, b"\xff\xfe", b"null",
                   bytes(huge), b"L" + good[1:], good[:1] + b"\x09" + good[2:], b"x" * (4 << 20)]

            def poke():
                for payload in bad:
                    s_pub.put(keys.estimate("t", 2), payload)
                    time.sleep(0.01)
                    bus.neighbour_estimates()
                return bus.dropped >= len(bad)

            assert _wait(poke)
            assert bus.neighbour_estimates()[2] is None
        finally:
            bus.close()


def test_co_hosted_agents_decode_each_sample_once_and_each_counts_its_own_drops():
    """Two agents of one host hear agent 3 on one Zenoh session: one decode per sample for both (SharedDecoding),
    each with its own value slot, and a bad sample dropped and counted by each."""
    port = _port()
    with open_session(SessionSpec(listen=(f"tcp/127.0.0.1:{port}",))) as s_pub, \
            open_session(SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{port}",))) as s_host:
        shared, calls = SharedDecoding(), []

        class CountingBounds(Bounds):
            def estimate(self, payload: bytes) -> Estimate:
                calls.append(payload)
                return super().estimate(payload)

        bounds = CountingBounds(np.full(3, -100.0), np.full(3, 100.0), 30.0)  # the host's one (bounds_for)
        buses = [AgentBus(s_host, "t", i, TopologyReader((1, 2, 3)), bounds=bounds, shared=shared) for i in (1, 2)]
        for bus in buses:
            bus.set_neighbours({3}, hears_leader=False)
        try:
            seq = 0

            def both_heard() -> bool:
                nonlocal seq
                seq += 1
                s_pub.put(keys.estimate("t", 3), Estimate(seq, time.time(), np.full(3, 3.0), np.zeros(3),
                                                          np.zeros(3)).encode())
                time.sleep(0.01)
                got = [b.neighbour_estimates()[3] for b in buses]
                return all(g is not None and g.value.seq == seq for g in got)

            assert _wait(both_heard)
            values = [b.neighbour_estimates()[3].value for b in buses]
            assert values[0] is values[1]  # one decode served both
            assert len(calls) <= seq  # never one decode per subscriber per sample
            assert not values[0].p_hat.flags.writeable  # a shared value cannot be changed by one of them
            s_pub.put(keys.estimate("t", 3), b"garbage")
            assert _wait(lambda: all(b.dropped == 1 for b in buses))
        finally:
            for bus in buses:
                bus.close()
