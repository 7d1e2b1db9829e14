"""What a ground station does with the vehicle over real UDP: pymavlink's MAVFTP parameter download, the
parameter protocol, and a mission uploaded, downloaded and flown."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from pymavlink import mavftp, mavutil

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import Px4Mode, mavlink2
from simvehicle.param_table import PARAMS
from simvehicle_harness import MavClient, VehicleProcess

pytestmark = pytest.mark.integration
M = mavlink2


def test_mavftp_parameter_download_over_udp(vehicle: VehicleProcess, tmp_path) -> None:
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.vehicle_port}", source_system=255,
                                      source_component=190)
    try:
        deadline = time.monotonic() + 10
        while conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3) is None:
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            assert time.monotonic() < deadline, "the vehicle did not answer"
        t0 = time.monotonic()
        ftp = mavftp.MAVFTP(conn, 1, 1)
        ftp.cmd_getparams([str(tmp_path / "p.parm"), str(tmp_path / "d.parm")])
        ret = ftp.process_ftp_reply("OpenFileRO", timeout=10)
        elapsed = time.monotonic() - t0
        assert ret.error_code == mavftp.FtpError.Success, ret
        assert len((tmp_path / "p.parm").read_text().splitlines()) == len(PARAMS)
        assert elapsed < 5.0, elapsed
        ret = ftp.cmd_get(["/fs/microsd/log", str(tmp_path / "x")])
        ret = ftp.process_ftp_reply("OpenFileRO", timeout=5)
        assert ret.error_code != mavftp.FtpError.Success  # a NAK, at once
    finally:
        conn.close()


def _item(seq: int, lat: float, lon: float, up: float) -> dict:
    return dict(seq=seq, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=M.MAV_CMD_NAV_WAYPOINT,
                current=int(seq == 0), autocontinue=1, param1=0.0, param2=1.0, param3=0.0, param4=math.nan,
                x=round(lat * 1e7), y=round(lon * 1e7), z=up, mission_type=0)


def test_mission_round_trip_and_flight_over_udp(gcs: MavClient) -> None:
    home = gcs.wait_for("HOME_POSITION")
    lat0, lon0 = home.latitude / 1e7, home.longitude / 1e7
    items = [_item(k, *enu_offset_to_geodetic(np.array(off), lat0, lon0, 0.0)[:2], 2.5)
             for k, off in enumerate([(0.0, 0.0, 0.0), (3.0, 0.0, 0.0), (3.0, 3.0, 0.0)])]
    t0 = time.monotonic()
    gcs.send(gcs.mav.mission_count_encode(1, 1, len(items), 0))
    while True:
        got = None
        end = time.monotonic() + 2.0
        while got is None and time.monotonic() < end:
            gcs.pump(0.02)
            got = next((r.msg for r in gcs.log if r.t >= t0 and r.msg.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")), None)
        assert got is not None
        t0 = next(r.t for r in gcs.log if r.msg is got) + 1e-9
        if got.get_type() == "MISSION_ACK":
            assert got.type == M.MAV_MISSION_ACCEPTED
            break
        gcs.send(gcs.mav.mission_item_int_encode(target_system=1, target_component=1, **items[got.seq]))
    gcs.send(gcs.mav.mission_request_list_encode(1, 1, 0))
    assert gcs.wait_for("MISSION_COUNT", since=t0).count == 3
    gcs.send(gcs.mav.mission_request_int_encode(1, 1, 2, 0))
    assert gcs.wait_for("MISSION_ITEM_INT", lambda m: m.seq == 2).x == items[2]["x"]
    ack = gcs.command(M.MAV_CMD_MISSION_START, 0, 2)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    gcs.wait_for("HEARTBEAT", lambda m: m.custom_mode == Px4Mode.MISSION.custom_mode, timeout=3.0)
    gcs.wait_for("MISSION_ITEM_REACHED", lambda m: m.seq == 2, timeout=20.0)
    gps = gcs.wait_for("GPS_RAW_INT", since=time.monotonic())
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX
