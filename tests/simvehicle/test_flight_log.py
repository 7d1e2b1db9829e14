"""The vehicle's ULog: the bytes of the format (header, flag bits, formats, data, sync), read back by pyulog with
PX4's topic and field names; the logged local position is the true state; a log cut anywhere still opens."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from gcs.control.frames import enu_to_ned
from gcs.mavlink import ulog
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.mavlink.ulog_topics import NAV_STATE, VEHICLE_LOCAL_POSITION
from simvehicle.flight_log import flight_log_path

from .inproc import InProcessVehicle

pyulog = pytest.importorskip("pyulog")


def test_the_header_and_flag_bits_are_the_formats():
    b = ulog.header(1234)
    assert b[:7] == b"ULog\x01\x12\x35" and b[7] == 1 and struct.unpack("<Q", b[8:16])[0] == 1234
    size, kind = struct.unpack("<HB", b[16:19])
    assert kind == ord("B") and size == 40 and len(b) == 19 + 40 and b[19:] == bytes(40)


def test_a_topic_packs_its_fields_in_order_without_padding():
    t = ulog.Topic("demo", (("uint64_t", "timestamp"), ("float[3]", "xyz"), ("uint8_t", "n"), ("double", "d")))
    assert t.format == "demo:uint64_t timestamp;float[3] xyz;uint8_t n;double d;"
    raw = t.pack((7, [1.0, 2.0, 3.0], 9, 0.5))
    assert len(raw) == t.size == 8 + 12 + 1 + 8 and struct.unpack("<Q3fBd", raw) == (7, 1.0, 2.0, 3.0, 9, 0.5)
    d = ulog.data(3, t, (7, [1.0, 2.0, 3.0], 9, 0.5))
    assert struct.unpack("<HBH", d[:5]) == (2 + t.size, ord("D"), 3) and d[5:] == raw
    with pytest.raises(ulog.ULogError):
        ulog.Topic("bad", (("float", "x"),))  # no timestamp first
    with pytest.raises(ulog.ULogError):
        ulog.Topic("bad", (("uint64_t", "timestamp"), ("quaternion", "q")))


def test_a_logged_string_carries_the_severity_as_an_ascii_digit():
    m = ulog.logged_string(mavlink2.MAV_SEVERITY_WARNING, 99, "hi")
    assert m[3] == ord("4") and struct.unpack("<Q", m[4:12])[0] == 99 and m[12:] == b"hi"


def _fly(tmp_path, seconds=4.0):
    """Arm, take off and fly; the true NED position at each fake-time microsecond the vehicle stepped, and the
    STATUSTEXTs it sent."""
    v = InProcessVehicle(agent=2, flight_log_dir=tmp_path)
    truth, texts = {}, []

    def step_for(s):
        for _ in range(round(s / 0.005)):
            v.step()
            veh = v.vehicle
            truth[int(round(v.t * 1e6))] = enu_to_ned(veh.body.p - veh.spawn)
            texts.extend(m.text for m in v.inbox if m.get_type() == "STATUSTEXT")
            v.inbox.clear()

    v.send(v.mav.command_long_encode(2, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    step_for(0.1)
    v.send(v.mav.command_long_encode(2, 1, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0))
    step_for(seconds)
    return v, truth, texts


def test_pyulog_reads_the_true_state_with_px4s_names(tmp_path):
    v, truth, texts = _fly(tmp_path)
    path = flight_log_path(tmp_path, 2)
    v.close()
    log = pyulog.ULog(str(path))
    names = {d.name for d in log.data_list}
    assert {"vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity", "vehicle_attitude_setpoint",
            "vehicle_status", "battery_status", "vehicle_command", "vehicle_command_ack"} <= names
    lp = log.get_dataset("vehicle_local_position").data
    assert len(lp["x"]) == pytest.approx(4.1 / VEHICLE_LOCAL_POSITION.interval_s, abs=3)  # PX4's 10 Hz
    matched = [int(t) for t in lp["timestamp"] if int(t) in truth]
    assert len(matched) >= len(lp["x"]) - 1  # the one at boot precedes the first step
    for t, x, y, z in zip(lp["timestamp"], lp["x"], lp["y"], lp["z"]):
        if int(t) in truth:
            np.testing.assert_allclose((x, y, z), truth[int(t)], atol=1e-5)
    assert lp["z"][-1] < -1.0  # it climbed (NED: up is negative)
    st = log.get_dataset("vehicle_status").data
    assert NAV_STATE[Px4Mode.TAKEOFF] in set(st["nav_state"]) and 2 in set(st["arming_state"])
    cmd = log.get_dataset("vehicle_command").data
    assert list(cmd["command"]) == [mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_CMD_NAV_TAKEOFF]
    ack = log.get_dataset("vehicle_command_ack").data
    assert list(ack["result"]) == [mavlink2.MAV_RESULT_ACCEPTED] * 2
    assert log.msg_info_dict["sys_name"] == "PX4"
    assert log.initial_parameters["MAV_SYS_ID"] == 2
    assert texts and [m.message for m in log.logged_messages] == texts  # every STATUSTEXT, in order


def test_a_parameter_change_is_logged_in_flight(tmp_path):
    v = InProcessVehicle(agent=1, flight_log_dir=tmp_path)
    v.send(v.mav.param_set_encode(1, 1, b"COM_OF_LOSS_T", 2.5, mavlink2.MAV_PARAM_TYPE_REAL32))
    v.run(0.5)
    v.close()
    log = pyulog.ULog(str(flight_log_path(tmp_path, 1)))
    assert log.initial_parameters["COM_OF_LOSS_T"] != 2.5
    assert [(name, pytest.approx(value)) for _, name, value in log.changed_parameters] == [("COM_OF_LOSS_T", 2.5)]


def test_a_log_cut_mid_write_still_opens(tmp_path):
    v, _, _ = _fly(tmp_path, seconds=2.0)
    path = flight_log_path(tmp_path, 2)
    v.vehicle.flight_log._flush()  # what a killed vehicle leaves: no closing sync  # noqa: SLF001
    whole = path.read_bytes()
    v.close()
    for cut in (len(whole) - 1, len(whole) - 37, len(whole) // 2 + 3):
        path.write_bytes(whole[:cut])
        log = pyulog.ULog(str(path))
        lp = log.get_dataset("vehicle_local_position").data
        assert 0 < len(lp["x"]) and np.all(np.isfinite(lp["x"]))


def test_a_vehicle_started_again_writes_a_new_log_beside_the_first(tmp_path):
    for _ in range(2):
        InProcessVehicle(agent=3, flight_log_dir=tmp_path).close()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vehicle_3.2.ulg", "vehicle_3.ulg"]
    for p in tmp_path.iterdir():
        assert pyulog.ULog(str(p)).msg_info_dict["sys_name"] == "PX4"
