"""The vehicle over loopback UDP, with pymavlink as the client (a real subprocess each test)."""
from __future__ import annotations

import math
import struct
import time

import pytest

from simvehicle_harness import MavClient, VehicleProcess
from gcs.mavlink.px4 import Px4Mode, mavlink2

pytestmark = pytest.mark.integration

OFFBOARD_P1 = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED


def _set_mode(c: MavClient, mode: Px4Mode) -> "mavlink2.MAVLink_message":
    main, sub = mode.value
    return c.command(mavlink2.MAV_CMD_DO_SET_MODE, OFFBOARD_P1, main, sub)


def _heartbeat_shows(c: MavClient, pred, timeout: float = 3.0) -> "mavlink2.MAVLink_message":
    return c.wait_for("HEARTBEAT", pred, timeout, since=time.monotonic())


def test_heartbeat_fields_from_boot(gcs: MavClient) -> None:
    hb = gcs.wait_for("HEARTBEAT")
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == mavlink2.MAV_COMP_ID_AUTOPILOT1
    assert hb.type == mavlink2.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink2.MAV_AUTOPILOT_PX4
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == Px4Mode.HOLD.custom_mode and hb.system_status == mavlink2.MAV_STATE_STANDBY
    assert hb.mavlink_version == 3
    assert gcs.wait_for("EXTENDED_SYS_STATE").landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
    lp = gcs.wait_for("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == (0.0, 0.0, 0.0)  # origin at the spawn point


def test_arm_ack_and_disarm(gcs: MavClient) -> None:
    ack = gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert (ack.target_system, ack.target_component) == (gcs.sysid, mavlink2.MAV_COMP_ID_MISSIONPLANNER)
    _heartbeat_shows(gcs, lambda m: m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == mavlink2.MAV_RESULT_ACCEPTED
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 3).result == mavlink2.MAV_RESULT_DENIED


def test_offboard_needs_fresh_setpoints_when_armed(gcs: MavClient) -> None:
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink2.MAV_RESULT_ACCEPTED
    assert _set_mode(gcs, Px4Mode.OFFBOARD).result == mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    gcs.stream_setpoints(0.5)
    assert _set_mode(gcs, Px4Mode.OFFBOARD).result == mavlink2.MAV_RESULT_ACCEPTED
    gcs.setpoint()
    hb = _heartbeat_shows(gcs, lambda m: m.custom_mode == Px4Mode.OFFBOARD.custom_mode)
    assert hb.base_mode == 145  # §1.1: OFFBOARD armed


def test_offboard_loss_falls_back_to_hold_after_timeout(gcs: MavClient) -> None:
    gcs.stream_setpoints(0.3)
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink2.MAV_RESULT_ACCEPTED
    assert _set_mode(gcs, Px4Mode.OFFBOARD).result == mavlink2.MAV_RESULT_ACCEPTED
    gcs.stream_setpoints(0.5, thrust=0.3)
    last_sp = time.monotonic()
    text = gcs.wait_for("STATUSTEXT", lambda m: "Offboard loss" in m.text, timeout=3.0, since=last_sp)
    t_text = next(r.t for r in gcs.log if r.msg is text)
    assert 0.9 <= t_text - last_sp <= 1.4  # COM_OF_LOSS_T = 1.0 s, one wake and loopback latency
    hb = _heartbeat_shows(gcs, lambda m: m.custom_mode == Px4Mode.HOLD.custom_mode)
    assert hb.system_status == mavlink2.MAV_STATE_CRITICAL


@pytest.mark.vehicle_overrides("vehicle.offboard_loss_action=land")
def test_offboard_loss_can_land_instead(gcs: MavClient) -> None:
    gcs.stream_setpoints(0.3)
    gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert _set_mode(gcs, Px4Mode.OFFBOARD).result == mavlink2.MAV_RESULT_ACCEPTED
    gcs.stream_setpoints(0.6, thrust=0.3)  # on the ground: LAND then touchdown -> disarm
    # landed at once (it was on the ground), disarmed, it leaves Land (a mode PX4 does not arm in) for Hold, as PX4
    _heartbeat_shows(gcs, lambda m: m.custom_mode == Px4Mode.HOLD.custom_mode
                     and not m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, timeout=4.0)
    said = [r.msg.text for r in gcs.log if r.msg.get_type() == "STATUSTEXT"]
    assert "Offboard loss, failsafe: LAND" in said and "Landing detected, disarmed" in said, said


def _rate(c: MavClient, kind: str, window: float) -> float:
    t0 = time.monotonic()
    c.pump(window)
    return sum(1 for r in c.log if r.t >= t0 and r.msg.get_type() == kind) / window


def test_default_rates_and_set_message_interval(gcs: MavClient) -> None:
    gcs.pump(0.5)
    rates = {k: _rate(gcs, k, 2.0) for k in ("LOCAL_POSITION_NED",)}
    assert rates["LOCAL_POSITION_NED"] == pytest.approx(30.0, rel=0.2)  # PX4 onboard default
    ack = gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10_000)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert _rate(gcs, "LOCAL_POSITION_NED", 2.0) == pytest.approx(100.0, rel=0.2)
    gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_ATTITUDE, -1)
    gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_SYS_STATUS, 0)  # default 5 Hz
    t0 = time.monotonic()
    gcs.pump(2.0)
    counts = {k: sum(1 for r in gcs.log if r.t >= t0 + 0.1 and r.msg.get_type() == k) for k in ("ATTITUDE", "SYS_STATUS")}
    assert counts["ATTITUDE"] == 0 and counts["SYS_STATUS"] == pytest.approx(1.9 * 5, rel=0.2)
    assert gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1e5).result == mavlink2.MAV_RESULT_FAILED


def test_requests_params_mission_ping_and_targeting(vehicle: VehicleProcess) -> None:
    c = MavClient(vehicle.vehicle_port)  # ephemeral port: replies go to the last peer heard
    try:
        c.connect()
        ack = c.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
        av = c.wait_for("AUTOPILOT_VERSION")
        assert av.capabilities & mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2 and av.flight_sw_version >> 24 == 1
        assert c.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, mavlink2.MAVLINK_MSG_ID_HOME_POSITION).result == 0
        home = c.wait_for("HOME_POSITION")
        assert home.latitude != 0 and (home.x, home.y, home.z) == (0.0, 0.0, 0.0)
        assert c.command(31337).result == mavlink2.MAV_RESULT_UNSUPPORTED
        t0 = time.monotonic()
        c.send(c.mav.command_long_encode(7, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
        c.pump(0.5)
        assert not any(r.t >= t0 and r.msg.get_type() == "COMMAND_ACK" for r in c.log)  # not ours: no ACK
        assert not c.latest("HEARTBEAT").base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        c.send(c.mav.ping_encode(123456, 42, 0, 0))
        ping = c.wait_for("PING", lambda m: m.seq == 42)
        assert (ping.time_usec, ping.target_system) == (123456, c.sysid)
        c.send(c.mav.param_request_list_encode(1, 1))
        c.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T" and m.param_value == 1.0)
        c.send(c.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 0.5, mavlink2.MAV_PARAM_TYPE_REAL32))
        c.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T" and m.param_value == 0.5)
        c.send(c.mav.param_request_read_encode(1, 1, b"MPC_THR_HOVER", -1))
        assert c.wait_for("PARAM_VALUE", lambda m: m.param_id == "MPC_THR_HOVER").param_value == 0.5
        c.send(c.mav.mission_request_list_encode(1, 1, 0))
        assert c.wait_for("MISSION_COUNT").count == 0
    finally:
        c.close()


def test_malformed_input_is_counted_and_survived(vehicle: VehicleProcess, gcs: MavClient) -> None:
    good = gcs.codec.encode(gcs.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    unknown = bytearray(good)
    unknown[7:10] = struct.pack("<I", 0xABCDE)[:3]  # a message id nobody defines
    junk = [b"", b"\x00" * 300, b"garbage!", good[:5], bytes(bad_crc), bytes(unknown), bytes(range(256)) * 4]
    for data in junk * 20:
        gcs.send_raw(data)
    for q, thrust in [((math.nan, 0, 0, 0), 0.5), ((0.5, 0.5, 0, 0), 0.5), ((1, 0, 0, 0), 1.5), ((1, 0, 0, 0), -0.1),
                      ((1, 0, 0, 0), math.nan), ((1, 0, 0, 0), math.inf)]:
        gcs.setpoint(q=q, thrust=thrust)
    gcs.setpoint(mask=mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, thrust=0.5)  # body rates only
    t0 = time.monotonic()
    status = gcs.wait_for("SYS_STATUS", lambda m: m.errors_comm >= 7 * 20 - 20 + 7, timeout=3.0, since=t0)
    assert status.errors_comm > 0
    # Still alive at its rates, and it never applied any of the bad setpoints (it is disarmed and level).
    assert _rate(gcs, "LOCAL_POSITION_NED", 1.0) == pytest.approx(30.0, rel=0.25)
    gcs.wait_for("HEARTBEAT", since=time.monotonic())
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink2.MAV_RESULT_ACCEPTED
    assert "rejected" in vehicle.output() and "bad_data=" in vehicle.output()  # the log line
