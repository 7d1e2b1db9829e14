"""What ground-station tools see of one simulated vehicle: MAVProxy's `param fetch` time (MAVProxy itself
if installed, and pymavlink's MAVFTP + PARAM_REQUEST_LIST logic), the PX4-typed parameters, a MAVSDK mission
round trip and flight (if the `mavsdk` wheel is installed), and the GPS fix MAVSDK reports. Prints figures.

    python bench/bench_gcs_tools.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "integration" / "simvehicle"))

from simvehicle_harness import start_vehicle  # noqa: E402

from simvehicle.param_table import INT32, PARAMS  # noqa: E402


def mavproxy_param_fetch(port: int) -> float | None:
    """Seconds from MAVProxy's start until it reports every parameter (its default: MAVFTP first)."""
    exe = shutil.which("mavproxy.py")
    if exe is None:
        return None
    t0 = time.monotonic()
    p = subprocess.Popen([exe, f"--master=udpout:127.0.0.1:{port}", "--source-system=255", "--non-interactive",
                          "--default-modules=param,ftp", "--cmd=param fetch"], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, cwd=tempfile.mkdtemp())
    done = None
    try:
        assert p.stdout is not None
        deadline = t0 + 30
        for line in p.stdout:
            if re.search(rf"(Received|got) {len(PARAMS)} param", line, re.I) or "ftp param" in line.lower() and str(len(PARAMS)) in line:
                done = time.monotonic() - t0
                break
            if time.monotonic() > deadline:
                break
    finally:
        p.terminate()
        p.wait(5)
    return done


def pymavlink_fetch(port: int) -> tuple[float, float]:
    """(MAVFTP download s, PARAM_REQUEST_LIST s) with pymavlink, as MAVProxy does each."""
    from pymavlink import mavftp, mavutil

    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    while conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.3) is None:
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
    t0 = time.monotonic()
    tmp = Path(tempfile.mkdtemp())
    ftp = mavftp.MAVFTP(conn, 1, 1)
    ftp.cmd_getparams([str(tmp / "p.parm"), str(tmp / "d.parm")])
    ftp.process_ftp_reply("OpenFileRO", timeout=10)
    t_ftp = time.monotonic() - t0
    t0 = time.monotonic()
    conn.mav.param_request_list_send(1, 1)
    seen: set[int] = set()
    while len(seen) < len(PARAMS) and time.monotonic() - t0 < 10:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if m is not None and m.param_index < len(PARAMS):
            seen.add(m.param_index)
    t_list = time.monotonic() - t0
    conn.close()
    return t_ftp, t_list


def mavsdk_mission(port: int) -> dict | None:
    """MAVSDK: connect, read MAV_SYS_ID as an int, upload + download 5 waypoints, arm, fly them; GPS fix."""
    try:
        from mavsdk import Mavsdk, Configuration, ComponentType
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
        from mavsdk.plugins.param import Param
        from mavsdk.plugins.telemetry import Telemetry
    except ImportError:
        return None
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = sdk.first_autopilot(10.0)
    out: dict = {}
    tel, mission, action, param = Telemetry(system), Mission(system), Action(system), Param(system)
    out["sysid"] = param.get_param_int("MAV_SYS_ID")
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        gps = tel.gps_info()
        if gps.num_satellites > 0:
            break
        time.sleep(0.2)
    out["gps"] = f"{gps.fix_type.name}, {gps.num_satellites} satellites"
    home = tel.home()
    lat0, lon0 = home.latitude_deg, home.longitude_deg
    deg = 1 / 111_111
    pts = [(0, 0), (5, 0), (5, 5), (0, 5), (0, 0)]
    items = [MissionItem(latitude_deg=lat0 + n * deg, longitude_deg=lon0 + e * deg / math.cos(math.radians(lat0)),
                         relative_altitude_m=3.0, speed_m_s=3.0, is_fly_through=False, acceptance_radius_m=1.0,
                         camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE)
             for e, n in pts]
    t0 = time.monotonic()
    mission.upload_mission(MissionPlan(items))
    back = mission.download_mission()
    out["round_trip_s"] = time.monotonic() - t0
    out["downloaded"] = len(back.mission_items)
    action.arm()
    t0 = time.monotonic()
    mission.start_mission()
    while not mission.is_mission_finished() and time.monotonic() - t0 < 60:
        time.sleep(0.2)
    out["flown_s"] = time.monotonic() - t0 if mission.is_mission_finished() else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n_int = sum(1 for d in PARAMS if d.type == INT32)
    print(f"PX4 parameters: {len(PARAMS)} ({n_int} INT32, {len(PARAMS) - n_int} REAL32)")
    mp, ftp_t, list_t = [], [], []
    for _ in range(args.repeat):
        vp = start_vehicle()
        try:
            time.sleep(1.5)  # the interpreter imports numpy and pymavlink first
            t = mavproxy_param_fetch(vp.vehicle_port)
            if t is not None:
                mp.append(t)
            a, b = pymavlink_fetch(vp.vehicle_port)
            ftp_t.append(a)
            list_t.append(b)
        finally:
            vp.stop()
            vp.log_file.close()
    if mp:
        print(f"MAVProxy `param fetch` (its defaults, FTP first), from MAVProxy start: median {statistics.median(mp):.2f} s "
              f"over {len(mp)} runs")
    else:
        print("MAVProxy: not installed or did not report the parameters")
    print(f"pymavlink MAVFTP @PARAM/param.pck download: median {statistics.median(ftp_t) * 1e3:.0f} ms; "
          f"PARAM_REQUEST_LIST of all: median {statistics.median(list_t) * 1e3:.0f} ms")
    vp = start_vehicle()
    try:
        res = mavsdk_mission(vp.gcs_port)
    finally:
        vp.stop()
        vp.log_file.close()
    if res is None:
        print("MAVSDK: not installed")
    else:
        print(f"MAVSDK: get_param_int(MAV_SYS_ID) = {res['sysid']}; GPS {res['gps']}; mission of 5 waypoints: "
              f"upload + download {res['round_trip_s']:.2f} s ({res['downloaded']} items back), "
              f"flown in MISSION in {res['flown_s']:.1f} s" if res['flown_s'] else f"MAVSDK: {res}")


if __name__ == "__main__":
    main()
