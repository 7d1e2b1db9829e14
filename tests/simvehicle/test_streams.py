"""PX4's default streams per link mode, their fields, SET_MESSAGE_INTERVAL, and what the agent leaves on."""
from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from gcs.agent.vehicle_client import CONSUMED_STREAMS, STATE_STREAM, VehicleClient, unused_streams
from gcs.agent.vehicle_view import VehicleView
from gcs.mavlink.px4 import NORMAL_STREAM_RATES_HZ, ONBOARD_STREAM_RATES_HZ, mavlink2
from simvehicle.streams import ENCODERS

from .inproc import InProcessVehicle

M = mavlink2


def _rates(v: InProcessVehicle, seconds: float = 2.0) -> dict[str, float]:
    return {k: n / seconds for k, n in Counter(m.get_type() for m in v.run(seconds)).items()}


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=4)
    yield ip
    ip.close()


def test_onboard_link_streams_px4s_defaults(v: InProcessVehicle) -> None:
    rates = _rates(v)
    for msg_id, hz in ONBOARD_STREAM_RATES_HZ.items():
        name = M.mavlink_map[msg_id].msgname
        assert rates.get(name, 0.0) == pytest.approx(hz, rel=0.15, abs=0.5), name
    assert "ODOMETRY" in rates and "TIMESYNC" in rates and "SYSTEM_TIME" in rates


def test_gcs_link_streams_the_normal_mode_defaults() -> None:
    ip = InProcessVehicle("mavlink.gcs_link=true", agent=1)
    try:
        ip.transport = ip.vehicle.servers[1].transport
        rates = _rates(ip)
        assert {M.mavlink_map[m].msgname for m in NORMAL_STREAM_RATES_HZ} == set(rates)
        assert rates["VFR_HUD"] == pytest.approx(4.0, abs=0.5) and "TIMESYNC" not in rates and "ODOMETRY" not in rates
    finally:
        ip.close()


def test_gps_fix_time_and_hud_fields(v: InProcessVehicle) -> None:
    gps = v.wait_for("GPS_RAW_INT")
    glob = v.wait_for("GLOBAL_POSITION_INT")
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 8 and gps.eph == 70
    assert abs(gps.lat - glob.lat) < 20 and abs(gps.lon - glob.lon) < 20 and gps.alt == glob.alt
    assert gps.time_usec >= 1_230_768_000 * 10**6  # UTC, as mavsummarize expects
    st = v.wait_for("SYSTEM_TIME")
    assert abs(st.time_unix_usec - (1.7e9 + v.t) * 1e6) < 0.05e6
    hud = v.wait_for("VFR_HUD")
    assert math.isnan(hud.airspeed) and hud.throttle == 0 and hud.alt == pytest.approx(glob.alt / 1e3, abs=1e-3)
    ts = v.wait_for("TIMESYNC")
    assert ts.tc1 == 0 and abs(ts.ts1 - v.t * 1e9) < 0.02e9  # PX4's request: boot time in ns
    v.send(v.mav.timesync_encode(tc1=0, ts1=123))
    answer = v.wait_for("TIMESYNC", lambda m: m.ts1 == 123)
    assert answer.tc1 > 0
    imu = v.wait_for("HIGHRES_IMU")
    assert imu.zacc == pytest.approx(-9.8, abs=0.05) and imu.fields_updated == 0x1FFF
    odo = v.wait_for("ODOMETRY")
    assert odo.frame_id == M.MAV_FRAME_LOCAL_NED and odo.estimator_type == M.MAV_ESTIMATOR_TYPE_AUTOPILOT
    av_id = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, av_id, 0, 0, 0, 0, 0, 0))
    av = v.wait_for("AUTOPILOT_VERSION")
    caps = av.capabilities
    assert caps & M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE and caps & M.MAV_PROTOCOL_CAPABILITY_FTP
    from gcs.runtime import os_release, source_revision
    assert av.flight_sw_version == (1 << 24) | (15 << 16) | 255  # PX4 v1.15.0, a release
    assert bytes(av.flight_custom_version) == (bytes.fromhex(source_revision()[:16]) if source_revision() else bytes(8))
    assert av.os_sw_version >> 24 == os_release()[0] and av.os_sw_version & 0xFF == 255
    assert caps & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT and caps & M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE


def test_set_message_interval_changes_any_default_stream(v: InProcessVehicle) -> None:
    gps = M.MAVLINK_MSG_ID_GPS_RAW_INT
    v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, gps, 50_000, 0, 0, 0, 0, 0))
    v.wait_for("COMMAND_ACK")
    assert _rates(v)["GPS_RAW_INT"] == pytest.approx(20.0, rel=0.1)
    v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, gps, -1, 0, 0, 0, 0, 0))
    v.wait_for("COMMAND_ACK")
    v.run(0.05)
    assert "GPS_RAW_INT" not in _rates(v, 1.0)


class _Link:
    """The agent's VehicleLink, sending into the in-process vehicle."""

    def __init__(self, v: InProcessVehicle) -> None:
        self.v, self.target_system, self.target_component = v, 4, 1
        self.counters = None

    @property
    def mav(self):
        return self.v.mav

    def send(self, msg) -> None:
        self.v.send(msg)


@pytest.mark.parametrize("frame", ["origin", "global"])
def test_the_agent_switches_off_every_default_stream_it_does_not_read(v: InProcessVehicle, frame: str) -> None:
    assert set(unused_streams(frame)) | set(CONSUMED_STREAMS) | set(STATE_STREAM.values()) >= set(ONBOARD_STREAM_RATES_HZ)
    assert set(ONBOARD_STREAM_RATES_HZ) <= set(ENCODERS)
    client, view = VehicleClient(_Link(v), 0.0), VehicleView(origin_enu_m=np.zeros(3), frame=frame)
    client.request_streams(frame, 100.0)
    for _ in range(400):  # one request at a time, each once it is acknowledged
        client.service(v.t, view)
        for m in v.run(0.01):
            view.handle(m, v.t)
        if not client.requests_pending:
            break
    assert client.requests_pending == 0 and client.request_retries == 0
    v.run(0.5)
    left = set(_rates(v))
    wanted = {"HEARTBEAT", "ATTITUDE_QUATERNION", "EXTENDED_SYS_STATE", "TIMESYNC", "SYS_STATUS",
              M.mavlink_map[STATE_STREAM[frame]].msgname}
    assert left == wanted, left ^ wanted


def test_flight_information_and_scaled_imu_stream_on_request(v: InProcessVehicle) -> None:
    for msg_id in (M.MAVLINK_MSG_ID_FLIGHT_INFORMATION, M.MAVLINK_MSG_ID_SCALED_IMU):  # as MAVSDK asks for them
        v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 200_000, 0, 0, 0, 0, 0))
        assert v.wait_for("COMMAND_ACK").result == M.MAV_RESULT_ACCEPTED
    imu = v.wait_for("SCALED_IMU")
    assert imu.zacc == pytest.approx(-1000, abs=2) and abs(imu.xacc) < 2  # at rest: -1 g along FRD z, in mg
    assert v.wait_for("FLIGHT_INFORMATION").arming_time_utc == 0  # disarmed
    v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    v.wait_for("COMMAND_ACK")
    info = v.wait_for("FLIGHT_INFORMATION")
    assert info.arming_time_utc > 1.7e15 and info.takeoff_time_utc == 0 and info.flight_uuid == (4 << 32) | 1
    v.send(v.mav.command_long_encode(4, 1, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0))
    assert v.wait_for("COMMAND_ACK").result == M.MAV_RESULT_DENIED  # PX4 does not reboot armed
