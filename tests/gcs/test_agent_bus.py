"""The graph is enforced by the transport: an agent's session only receives its in-neighbours."""
from __future__ import annotations

import socket
import time

import numpy as np

from gcs.bus import keys
from gcs.bus.agent_bus import AgentBus
from gcs.bus.messages import Estimate
from gcs.bus.session import SessionSpec, open_session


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
        bus = AgentBus(s_agent, "t", 1)
        bus.set_neighbours({2}, hears_leader=False)
        try:
            def send(seq):
                for j, pub in pubs.items():
                    pub.put(Estimate(j, seq, time.time(), np.full(3, j), np.zeros(3), np.zeros(3)).encode())

            seq = 0

            def heard(j):
                nonlocal seq
                seq += 1
                send(seq)
                return bus.neighbour_estimates(time.monotonic()).get(j) is not None

            assert _wait(lambda: heard(2))
            assert set(bus.neighbour_estimates(time.monotonic())) == {2}  # no subscription to 3: never delivered
            bus.set_neighbours({3}, hears_leader=False)
            assert _wait(lambda: heard(3))
            got = bus.neighbour_estimates(time.monotonic())
            assert set(got) == {3} and got[3].value.agent_id == 3
            assert bus.leader_state(time.monotonic()) is None
        finally:
            bus.close()
            for pub in pubs.values():
                pub.undeclare()


def test_malformed_estimate_is_dropped_and_counted():
    port = _port()
    with open_session(SessionSpec(listen=(f"tcp/127.0.0.1:{port}",))) as s_pub, \
            open_session(SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{port}",))) as s_agent:
        bus = AgentBus(s_agent, "t", 1)
        bus.set_neighbours({2}, hears_leader=False)
        try:
            bad = [b'{"id": 2, "p_hat": "nope"}', b'{"id": 2, "seq": 1, "t": 1, "p_hat": [1e999, 0, 0]}',
                   b'{"id": ' + b"9" * 400 + b'}', b"[" * 100_000, b"\xff\xfe", b"null"]

            def poke():
                for payload in bad:
                    s_pub.put(keys.estimate("t", 2), payload)
                    time.sleep(0.01)
                    bus.neighbour_estimates(time.monotonic())
                return bus.dropped >= len(bad)

            assert _wait(poke)
            assert bus.neighbour_estimates(time.monotonic())[2] is None
        finally:
            bus.close()
