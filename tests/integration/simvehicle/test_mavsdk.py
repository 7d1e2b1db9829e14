"""MAVSDK (the C++ library through MAVSDK-Python, a client nobody here wrote) flies a real simvehicle process
over UDP as it would fly PX4: offboard position then velocity, Return from the air, a QGroundControl plan
(TAKEOFF first, RTL last, with its geofence and rally point) imported by MAVSDK itself, and the flight log
downloaded over MAVLink and opened by pyulog."""
from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.log_files import LogFiles, LogFilesResult
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.offboard import Offboard, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import Telemetry
from pyulog import ULog

from simvehicle_harness import start_vehicle

pytestmark = pytest.mark.integration
PLAN = Path(__file__).resolve().parents[2] / "simvehicle" / "data" / "qgc_square.plan"


def wait(pred, timeout: float, what: str) -> float:
    """Seconds until pred() holds; fails naming `what` after `timeout`."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return time.monotonic() - t0
        time.sleep(0.05)
    raise AssertionError(f"{what} not within {timeout} s")


def test_mavsdk_flies_offboard_return_and_a_qgc_plan_then_downloads_the_log(tmp_path) -> None:
    vp = start_vehicle(run_dir=tmp_path)
    sdk = None
    try:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        sdk.add_any_connection(f"udpin://127.0.0.1:{vp.gcs_port}")
        system = sdk.first_autopilot(15.0)
        tel, action, off = Telemetry(system), Action(system), Offboard(system)
        param, mission, logs = Param(system), MissionRaw(system), LogFiles(system)
        wait(lambda: tel.health_all_ok(), 10.0, "health all ok")
        param.set_param_float("RTL_RETURN_ALT", 4.0)
        param.set_param_float("RTL_DESCEND_ALT", 3.0)
        param.set_param_float("MPC_LAND_SPEED", 1.5)  # quicker landings (CI's time): PX4's default is 0.7
        param.set_param_float("MPC_TKO_SPEED", 3.0)
        ned = lambda: tel.position_velocity_ned()  # noqa: E731

        # offboard: a position setpoint first (MAVSDK's start needs one), then a 5 m step, then a velocity
        off.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
        action.arm()
        off.start()
        wait(lambda: abs(ned().position.down_m + 3.0) < 0.2, 10.0, "offboard climb to 3 m")
        off.set_position_ned(PositionNedYaw(5.0, 0.0, -3.0, 0.0))
        step = wait(lambda: abs(ned().position.north_m - 5.0) < 0.2, 10.0, "the 5 m step")
        assert step <= 6.0  # 2.4 s of simulated flight; real time, so leave room for a busy machine
        off.set_velocity_ned(VelocityNedYaw(0.0, 1.5, 0.0, 0.0))
        wait(lambda: abs(ned().velocity.east_m_s - 1.5) < 0.15, 8.0, "1.5 m/s East")
        assert off.is_active()
        off.stop()

        # Return from the air: climb, home, land, disarm
        action.return_to_launch()
        wait(lambda: tel.flight_mode().name == "RETURN_TO_LAUNCH", 3.0, "Return mode")
        wait(lambda: not tel.armed(), 40.0, "landing and disarm after Return")
        p = ned().position
        assert math.hypot(p.north_m, p.east_m) < 1.0

        # a QGroundControl plan, imported by MAVSDK: TAKEOFF, waypoints, loiter, delay, RTL; fence and rally
        plan = mission.import_qgroundcontrol_mission(str(PLAN))
        mission.upload_geofence(plan.geofence_items)
        mission.upload_rally_points(plan.rally_items)
        mission.upload_mission(plan.mission_items)
        assert len(mission.download_mission()) == len(plan.mission_items)
        action.arm()
        mission.start_mission()
        wait(lambda: tel.in_air(), 10.0, "takeoff of the plan")
        wait(lambda: not tel.armed(), 90.0, "the plan flown to touchdown and disarm")
        p = ned().position
        assert math.hypot(p.north_m, p.east_m) < 1.0
        texts = vp.output()
        assert "Geofence violated" not in texts and "mission item 6 reached" in texts

        # the flight log over MAVLink (LOG_REQUEST_LIST / DATA), opened by pyulog
        entries = logs.get_entries()
        assert entries, "no log listed"
        done, result = threading.Event(), {}
        target = tmp_path / "downloaded.ulg"

        def progress(res, data, _ud) -> None:
            if res != LogFilesResult.NEXT:
                result["r"] = res
                done.set()
        t0 = time.monotonic()
        logs.download_log_file_async(entries[-1], str(target), progress)
        assert done.wait(20.0), "log download did not finish"
        assert result["r"] == LogFilesResult.SUCCESS, result
        took = time.monotonic() - t0
        names = {d.name for d in ULog(str(target)).data_list}
        assert {"vehicle_local_position", "vehicle_status", "vehicle_command"} <= names
        assert took < 10.0
    finally:
        if sdk is not None:
            sdk.destroy() if hasattr(sdk, "destroy") else None
        vp.stop()
        print(vp.output())
        vp.log_file.close()
