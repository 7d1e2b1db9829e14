"""Signing on a vehicle's two MAVLink links, in process: a forged frame cannot lock a sender out, and a
signed frame accepted on one link is a replay on the other (one replay state per vehicle)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from gcs.mavlink.codec import DropReason, MavCodec
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.signing import TIMESTAMP_UNITS_PER_S, ReplayGuard, Signing, new_signing
from gcs.scenario import load_scenario
from simvehicle.vehicle import SimVehicle

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
KEY = hashlib.sha256(b"swarmlink test key").digest()
WALL = 1.7e9
GCS_SYSID, GCS_COMPID, GCS_LINK = 255, mavlink2.MAV_COMP_ID_MISSIONPLANNER, 3
REQUEST = mavlink2.MAV_CMD_REQUEST_MESSAGE
DAY = 86_400 * TIMESTAMP_UNITS_PER_S


def memory(_endpoints) -> MemoryTransport:
    return MemoryTransport()


@pytest.fixture
def vehicle(tmp_path):
    key_file = tmp_path / "key"
    key_file.write_bytes(KEY)
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=true", "mavlink.signing.mode=required",
                                f"mavlink.signing.key_file={key_file}"])
    v = SimVehicle(sc, sc.agent(1), now=0.0, transports=memory, wall=WALL)
    assert len(v.servers) == 2  # the agent's link and the GCS link
    yield v
    v.close()


def _client(key: bytes, guard: ReplayGuard | None = None) -> MavCodec:
    codec = MavCodec(GCS_SYSID, GCS_COMPID)
    codec.set_signing(Signing(key, GCS_LINK, guard) if guard is not None else new_signing(key, GCS_LINK, WALL))
    return codec


def _request(codec: MavCodec) -> bytes:
    return codec.encode(codec.mav.command_long_encode(
        target_system=1, target_component=1, command=REQUEST, confirmation=0,
        param1=float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION), param2=0, param3=0, param4=0, param5=0, param6=0,
        param7=0))


def _acks(v: SimVehicle, link: int, reader: MavCodec) -> list[int]:
    msgs = [m for data in v.servers[link].transport.take_sent() for m in reader.decode(data).messages]
    return [m.result for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == REQUEST]


def _deliver(v: SimVehicle, link: int, frame: bytes, t: float) -> None:
    v.servers[link].transport.deliver(frame)
    v.serve(t)  # its links and state machine (no physics: nothing here flies)


def test_a_forged_future_timestamp_does_not_lock_the_genuine_sender_out(vehicle) -> None:
    genuine, reader = _client(KEY), _client(KEY)
    future = ReplayGuard(timestamp=vehicle.replay.timestamp + 365 * DAY)  # a year ahead, with the sender's ids
    forged = _client(hashlib.sha256(b"not the key").digest(), future)
    _deliver(vehicle, 0, _request(forged), 0.01)
    assert vehicle.servers[0].rejected[DropReason.BAD_SIGNATURE.value] == 1
    assert vehicle.replay.timestamp < future.timestamp  # the forged stamp never reached the replay state
    _deliver(vehicle, 0, _request(genuine), 0.02)
    assert _acks(vehicle, 0, reader) == [mavlink2.MAV_RESULT_ACCEPTED]  # not refused as "old timestamp"


def test_a_signed_frame_accepted_on_one_link_is_a_replay_on_the_other(vehicle) -> None:
    genuine, reader = _client(KEY), _client(KEY)
    frame = _request(genuine)
    _deliver(vehicle, 0, frame, 0.01)
    assert _acks(vehicle, 0, reader) == [mavlink2.MAV_RESULT_ACCEPTED]
    _deliver(vehicle, 1, frame, 0.02)  # captured on the agent's link, replayed on the GCS link
    assert _acks(vehicle, 1, reader) == []
    assert vehicle.servers[1].rejected[DropReason.REPLAYED.value] == 1
    _deliver(vehicle, 0, frame, 0.03)  # and on its own link again
    assert vehicle.servers[0].rejected[DropReason.REPLAYED.value] == 1
    _deliver(vehicle, 1, _request(genuine), 0.04)  # a fresh frame is fine on either link
    assert _acks(vehicle, 1, reader) == [mavlink2.MAV_RESULT_ACCEPTED]


def test_unsigned_and_wrongly_signed_commands_are_refused(vehicle) -> None:
    unsigned, reader = MavCodec(GCS_SYSID, GCS_COMPID), _client(KEY)
    _deliver(vehicle, 0, _request(unsigned), 0.01)
    _deliver(vehicle, 0, _request(_client(hashlib.sha256(b"other").digest())), 0.02)
    assert _acks(vehicle, 0, reader) == []
    assert vehicle.servers[0].rejected[DropReason.BAD_SIGNATURE.value] == 2
