"""What a ground station does with the vehicle over real UDP: pymavlink's MAVFTP parameter download and the
parameter protocol (a mission uploaded, downloaded and flown over UDP: test_mavsdk.py, by MAVSDK)."""
from __future__ import annotations

import time

import pytest
from pymavlink import mavftp, mavutil

from gcs.mavlink.px4 import mavlink2
from simvehicle.param_table import PARAMS
from simvehicle_harness import VehicleProcess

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

