"""A host's setpoints encoded together (`SetpointOutbox`) are the bytes each agent's client sends alone, frame by
frame: each from its own link, with that link's next sequence number, counted and recorded as sent; a signing link
sends its own at once."""
from __future__ import annotations

import math

import numpy as np

from gcs.agent.outbox import SetpointOutbox
from gcs.agent.vehicle_client import VehicleClient
from gcs.control.frames import euler_to_quat
from gcs.mavlink.codec import MavCodec
from gcs.mavlink.link import MavlinkLink
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.signing import new_signing

N = 5


def _clients(signed: tuple[int, ...] = ()) -> list[VehicleClient]:
    out = []
    for i in range(1, N + 1):
        codec = MavCodec(255, 190, signing=new_signing(bytes(range(32)), 1, 1.7e9) if i in signed else None)
        out.append(VehicleClient(MavlinkLink(MemoryTransport(), codec, target_system=i), 100.0))
    return out


def _setpoints(tick: int) -> list[tuple[np.ndarray, float]]:
    rng = np.random.default_rng(tick)
    return [(euler_to_quat(rng.uniform(-0.4, 0.4, 3)), float(rng.uniform(0.3, 0.8))) for _ in range(N)]


def test_the_outbox_sends_the_bytes_each_client_sends_alone() -> None:
    together, alone, outbox = _clients(), _clients(), SetpointOutbox()
    for tick in range(4):
        now = 100.0 + 0.01 * (tick + 1) + 1e-4 * math.pi
        for c, (q, thrust) in zip(together, _setpoints(tick)):
            c.setpoint(now, q, thrust, outbox)
        assert all(not c.link.transport.sent for c in together)  # nothing leaves before the host sends them all
        assert outbox.send() == N
        for c, (q, thrust) in zip(alone, _setpoints(tick)):
            c.setpoint(now, q, thrust)
        for a, b in zip(together, alone):
            assert a.link.transport.take_sent() == b.link.transport.take_sent()
            assert a.link.counters.sent == b.link.counters.sent == tick + 1
    assert outbox.send() == 0


def test_a_signing_link_sends_its_own_setpoint_at_once() -> None:
    clients, outbox = _clients(signed=(2,)), SetpointOutbox()
    for c, (q, thrust) in zip(clients, _setpoints(0)):
        c.setpoint(101.0, q, thrust, outbox)
    assert len(clients[1].link.transport.sent) == 1 and not clients[0].link.transport.sent
    assert outbox.send() == N - 1
    (frame,) = clients[1].link.transport.take_sent()
    assert frame[2] & 0x01  # signed
