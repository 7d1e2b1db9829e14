"""A host's fixed-rate telemetry encoded for all its vehicles at once sends what each vehicle's own encoders send:
the same messages with the same field values on every link, with sensor noise too, and each link's sequence
numbers still one after the other in the order its frames leave."""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.scenario import load_scenario
from simvehicle.host import VehicleHost
from simvehicle.setpoints import parse_attitude_target
from simvehicle.telemetry_batch import ATTITUDE_QUATERNION, LOCAL_POSITION_NED

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
WAKE_S = 0.005
SYS_STATUS = mavlink2.MAVLINK_MSG_ID_SYS_STATUS


def _flown(batched: bool, *overrides: str) -> list[list[bytes]]:
    """Every frame each link of a host of square4's four vehicles sent over 1.5 s of a tilted climb (one list per
    link), with the telemetry batched or each vehicle encoding its own."""
    sc = load_scenario(CONFIG, list(overrides))
    host = VehicleHost(sc, sc.ids, now=0.0, transports=lambda _ep: MemoryTransport(), wall=1.7e9)
    if not batched:
        host.telemetry = None
    sent: list[list[bytes]] = [[] for v in host.vehicles for _ in v.servers]
    try:
        for v in host.vehicles:
            v.fsm.on_setpoint(parse_attitude_target(7, (0.999, 0.0436, 0.0, 0.0), 0.7, 0.0))
            v.fsm.request_arm(0.0, True)
            assert v.fsm.request_mode(0.0, Px4Mode.OFFBOARD) == 0
        for k in range(1, 301):
            for v in host.vehicles:
                v.fsm.on_setpoint(parse_attitude_target(7, (0.999, 0.0436, 0.0, 0.0), 0.7, k * WAKE_S))
            host.tick(k * WAKE_S)
            links = [s.transport for v in host.vehicles for s in v.servers]
            for out, link in zip(sent, links):
                out.extend(link.take_sent())
        assert host.vehicles[0].body.p[2] > 0.3  # it flew (and tilted)
    finally:
        host.close()
    return sent


def _by_type(frames: list[bytes]) -> dict[int, list[bytes]]:
    """Each message type's payloads, in the order sent (the frame but its header and CRC: no sequence number)."""
    reader = MavCodec(255, 190)
    out: dict[int, list[bytes]] = defaultdict(list)
    for f in frames:
        (m,) = reader.decode(f).messages  # one datagram, one frame
        out[m.get_msgId()].append(f[10:-2])
    return out


def _values(payload: bytes, msg_type: type) -> tuple:
    return msg_type.unpacker.unpack(payload + bytes(msg_type.unpacker.size - len(payload)))


def _seqs(frames: list[bytes]) -> list[int]:
    return [f[4] for f in frames]


@pytest.mark.parametrize("overrides", [(), ("vehicle.noise.position_m=0.05", "vehicle.noise.velocity_mps=0.02",
                                            "vehicle.noise.attitude_rad=0.01")], ids=["calm", "noisy"])
def test_batched_telemetry_is_each_vehicles_own(overrides) -> None:
    batched, alone = _flown(True, *overrides), _flown(False, *overrides)
    assert len(batched) == len(alone) == 8  # four vehicles, an onboard and a GCS link each
    for link, (a, b) in enumerate(zip(batched, alone)):
        ta, tb = _by_type(a), _by_type(b)
        assert ta.keys() == tb.keys()
        for msg_id in ta.keys() - {SYS_STATUS}:  # (its load field is this process's CPU time)
            assert ta[msg_id] == tb[msg_id], (link, msg_id)  # the same payloads, in the same order
        if link % 2 == 0:  # an onboard link: PX4's rates, 30 and 50 Hz (the GCS link's are 1 and 10 Hz)
            assert len(ta[LOCAL_POSITION_NED]) > 40 and len(ta[ATTITUDE_QUATERNION]) > 70
        seqs = _seqs(a)
        assert all((y - x) % 256 == 1 for x, y in zip(seqs, seqs[1:])), link  # one after the other, as sent
    moved = np.array(_values(_by_type(batched[0])[LOCAL_POSITION_NED][-1],
                             mavlink2.MAVLink_local_position_ned_message)[1:4])
    assert np.linalg.norm(moved) > 0.3  # the values compared are a flight's, not zeros


def test_a_host_of_one_encodes_frame_by_frame_and_a_signing_link_is_not_taken() -> None:
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    one = VehicleHost(sc, (1,), now=0.0, transports=lambda _ep: MemoryTransport())
    many = VehicleHost(sc, sc.ids, now=0.0, transports=lambda _ep: MemoryTransport())
    try:
        assert one.telemetry is None and many.telemetry is not None
        server = many.vehicles[0].server
        assert many.telemetry.takes(LOCAL_POSITION_NED, server)
        server.use_signing_key(bytes(range(32)))
        assert not many.telemetry.takes(LOCAL_POSITION_NED, server)
    finally:
        one.close()
        many.close()


def test_a_wake_that_sends_the_heartbeat_sends_it_first() -> None:
    """A ground station locks onto a vehicle's address at its first HEARTBEAT: the first wake (every stream due)
    sends it before any position, as the vehicle's own scheduler orders them; later wakes send positions first."""
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    host = VehicleHost(sc, sc.ids, now=0.0, transports=lambda _ep: MemoryTransport(), wall=1.7e9)
    try:
        host.tick(0.0)
        ids = [f[7] | f[8] << 8 for f in host.vehicles[0].server.transport.take_sent()]
        assert ids[0] == mavlink2.MAVLINK_MSG_ID_HEARTBEAT and LOCAL_POSITION_NED in ids
        for k in range(1, 8):  # the next wakes with a position due and no heartbeat: the position goes first
            host.tick(k * WAKE_S)
            ids = [f[7] | f[8] << 8 for f in host.vehicles[0].server.transport.take_sent()]
            if LOCAL_POSITION_NED in ids and mavlink2.MAVLINK_MSG_ID_HEARTBEAT not in ids:
                assert ids[0] in (LOCAL_POSITION_NED, ATTITUDE_QUATERNION)
                break
        else:
            raise AssertionError("no wake sent a position without a heartbeat")
    finally:
        host.close()
