"""MAVLink 2 signing between controller and vehicle, and the vehicle's second (GCS) MAVLink instance."""
from __future__ import annotations

import hashlib
import time

import pytest

from simvehicle_harness import MavClient, free_port_bases, start_vehicle
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.signing import KEY_LEN, key_from_text, new_signing

pytestmark = pytest.mark.integration

PASSPHRASE = "swarmlink test key"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()
AUTOPILOT_VERSION = float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)


def _no_ack(c: MavClient, cmd: int, timeout: float = 1.0) -> bool:
    try:
        c.wait_for("COMMAND_ACK", lambda m: m.command == cmd, timeout, since=time.monotonic() - 0.01)
    except AssertionError:
        return True
    return False


def _request(c: MavClient) -> bytes:
    msg = c.mav.command_long_encode(1, 1, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    return c.codec.encode(msg)


@pytest.fixture
def signed_vehicle(monkeypatch):
    monkeypatch.setenv("SWARMLINK_MAVLINK_KEY", PASSPHRASE)
    v = start_vehicle("mavlink.signing.mode=required")
    yield v
    v.stop()


def test_key_text_forms():
    assert key_from_text(PASSPHRASE) == KEY
    assert key_from_text(KEY.hex()) == KEY and len(KEY) == KEY_LEN


def test_unsigned_wrong_key_and_replayed_frames_are_refused_signed_ones_accepted(signed_vehicle):
    unsigned = MavClient(signed_vehicle.vehicle_port)
    wrong = MavClient(signed_vehicle.vehicle_port)
    wrong.codec.set_signing(new_signing(hashlib.sha256(b"not the key").digest(), 7, time.time()))
    good = MavClient(signed_vehicle.vehicle_port)
    good.codec.set_signing(new_signing(KEY, 3, time.time()))
    try:
        hb = unsigned.connect()  # HEARTBEAT is accepted unsigned (as PX4 does), and the vehicle signs its own
        assert hb.autopilot == mavlink2.MAV_AUTOPILOT_PX4
        unsigned.send_raw(_request(unsigned))
        assert _no_ack(unsigned, mavlink2.MAV_CMD_REQUEST_MESSAGE)
        wrong.send_raw(_request(wrong))
        assert _no_ack(wrong, mavlink2.MAV_CMD_REQUEST_MESSAGE)
        frame = _request(good)
        good.send_raw(frame)
        ack = good.wait_for("COMMAND_ACK", lambda m: m.command == mavlink2.MAV_CMD_REQUEST_MESSAGE, 2.0)
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
        good.send_raw(frame)  # the same signed frame again: its timestamp is not newer
        assert _no_ack(good, mavlink2.MAV_CMD_REQUEST_MESSAGE)
        st = good.wait_for("SYS_STATUS", lambda m: m.errors_comm >= 3, 3.0, since=time.monotonic())
        assert st.errors_comm >= 3  # counted
        arm = good.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)  # signed commands still work
        assert arm.result == mavlink2.MAV_RESULT_ACCEPTED
    finally:
        for c in (unsigned, wrong, good):
            c.close()
    assert "bad_signature" in signed_vehicle.output()


def test_setup_signing_provisions_a_key_and_then_enforces_it():
    v = start_vehicle()
    c = MavClient(v.vehicle_port)
    try:
        c.connect()
        c.send(c.mav.setup_signing_encode(1, 1, list(KEY), 0))
        time.sleep(0.2)
        c.send_raw(_request(c))
        assert _no_ack(c, mavlink2.MAV_CMD_REQUEST_MESSAGE)  # unsigned now refused
        c.codec.set_signing(new_signing(KEY, 2, time.time()))
        c.send_raw(_request(c))
        ack = c.wait_for("COMMAND_ACK", lambda m: m.command == mavlink2.MAV_CMD_REQUEST_MESSAGE, 2.0,
                         since=time.monotonic() - 0.01)
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    finally:
        c.close()
        v.stop()


def test_gcs_link_serves_a_ground_station_on_its_own_ports():
    gcs_base, remote = free_port_bases()
    v = start_vehicle("mavlink.gcs_link=true", f"mavlink.gcs_link_base_port={gcs_base}",
                      f"mavlink.gcs_link_remote_port={remote}")
    qgc = MavClient(gcs_base, local_port=remote)  # like QGroundControl on 14550
    try:
        hb = qgc.wait_for("HEARTBEAT", timeout=5.0)  # sent to the remote port from boot
        assert hb.get_srcSystem() == 1 and hb.autopilot == mavlink2.MAV_AUTOPILOT_PX4
        qgc.send(qgc.mav.param_request_list_encode(1, 1))
        pv = qgc.wait_for("PARAM_VALUE", timeout=3.0)
        assert pv.param_count >= 1
        qgc.send(qgc.mav.mission_request_list_encode(1, 1, mavlink2.MAV_MISSION_TYPE_MISSION))
        assert qgc.wait_for("MISSION_COUNT", timeout=3.0).count == 0
        qgc.pump(1.0)
        kinds = {r.msg.get_type() for r in qgc.log}
        assert {"ATTITUDE", "GLOBAL_POSITION_INT", "SYS_STATUS"} <= kinds
    finally:
        qgc.close()
        v.stop()
