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
from gcs.mavlink.flight_log import flight_log_path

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
    from gcs.runtime import source_revision
    assert log.msg_info_dict["ver_sw"] == (source_revision() or "0" * 40) and log.msg_info_dict["ver_sw_release"] \
        == (1 << 24) | (15 << 16) | 255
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
    v.vehicle.flight_log.writer._flush()  # what a killed vehicle leaves: no closing sync  # noqa: SLF001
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


def test_a_data_block_is_the_same_bytes_as_its_messages_one_by_one():
    t = ulog.Topic("demo", (("uint64_t", "timestamp"), ("float[3]", "xyz"), ("uint8_t", "n"), ("bool", "ok")))
    one_by_one = b"".join(ulog.data(5, t, (k, [k + 0.5, -1.0, 2.0], k % 3, k % 2 == 0)) for k in range(4))
    k = np.arange(4)
    rows = ulog.data_rows(5, t, {"timestamp": k, "xyz": np.column_stack([k + 0.5, -np.ones(4), 2 * np.ones(4)]),
                                 "n": k % 3, "ok": k % 2 == 0}, 4)
    assert rows.tobytes() == one_by_one
    assert rows["xyz"].dtype == np.float32 and rows["timestamp"].dtype == np.uint64  # the logged types


def test_a_whole_series_logs_what_the_samples_one_by_one_log(tmp_path):
    """`gcs sim` writes a flight at once (`series`), simvehicle sample by sample: the same samples, the same
    values, in PX4's frames."""
    from gcs.mavlink.flight_log import FlightLogWriter, LogIdentity, SampleGrid
    rng = np.random.default_rng(5)
    t = np.arange(0, 3.0, 0.01)
    p, v, eta, omega, eta_d = (rng.normal(0, 1, (len(t), 3)) for _ in range(5))
    thrust = rng.uniform(0, 1, len(t))
    ident = lambda vid: LogIdentity(vehicle_id=vid, system_id=vid, component_id=1, origin=(47.0, 8.0, 400.0),  # noqa: E731
                                    parameters=[("MAV_SYS_ID", vid, True)], boot_wall_s=1.7e9)
    whole = FlightLogWriter(tmp_path, ident(1), boot_s=0.0)
    whole.series(SampleGrid.of(t), p_enu=p, v_enu=v, eta=eta, omega_flu=omega, eta_d=eta_d, thrust=thrust,
                 mode=Px4Mode.OFFBOARD, battery_v=16.2, cells=4)
    whole.close()
    single = FlightLogWriter(tmp_path, ident(2), boot_s=0.0)
    for k, now in enumerate(t):
        single.body(now, p_enu=p[k], v_enu=v[k], eta=eta[k], omega_flu=omega[k])
        single.setpoint(now, eta_d=eta_d[k], thrust=thrust[k])
        single.battery(now, voltage_v=16.2, cells=4, remaining=1.0)
        single.status(now, armed=True, took_off=True, mode=Px4Mode.OFFBOARD, failsafe=False, gcs_lost=False)
    single.close()
    a, b = (pyulog.ULog(str(flight_log_path(tmp_path, i))) for i in (1, 2))
    for topic in ("vehicle_local_position", "vehicle_attitude", "vehicle_angular_velocity",
                  "vehicle_attitude_setpoint", "battery_status"):
        da, db = a.get_dataset(topic).data, b.get_dataset(topic).data
        assert set(da) == set(db) and len(da["timestamp"]) > 10
        for name in da:
            np.testing.assert_array_equal(da[name], db[name], err_msg=f"{topic}.{name}")
    sa, sb = a.get_dataset("vehicle_status").data, b.get_dataset("vehicle_status").data
    assert list(sa["nav_state"]) == list(sb["nav_state"]) == [NAV_STATE[Px4Mode.OFFBOARD]] * len(sa["nav_state"])
    lp = a.get_dataset("vehicle_local_position").data
    np.testing.assert_allclose(lp["x"], p[::10, 1], rtol=1e-6)  # NED north = ENU y, every 0.1 s
    np.testing.assert_allclose(lp["z"], -p[::10, 2], rtol=1e-6)


def test_a_data_message_header_is_made_once_per_topic():
    t = ulog.Topic("demo", (("uint64_t", "timestamp"), ("float", "x")))
    assert t.data_header(7) + t.pack((1, 2.0)) == ulog.data(7, t, (1, 2.0))
