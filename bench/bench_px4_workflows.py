"""The ground-station workflows of issue 30 on one real simvehicle process, driven by MAVSDK 4.1 (as a user
would drive PX4): an offboard 5 m position step (time until it stays within 0.2 m, overshoot), Return from 6 m
out (touchdown distance from home, time), a QGroundControl plan (TAKEOFF .. RTL; touchdown distance, time) and
the download of the flight log (seconds, opened by pyulog). Prints medians and ranges of `--repeat` runs.

    python bench/bench_px4_workflows.py [--repeat 3]
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "integration" / "simvehicle"))

from simvehicle_harness import start_vehicle  # noqa: E402

PLAN = ROOT / "tests" / "simvehicle" / "data" / "qgc_square.plan"


def _wait(pred, timeout: float) -> float:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return time.monotonic() - t0
        time.sleep(0.02)
    raise RuntimeError(f"timed out after {timeout} s")


def one_run(run_dir: Path) -> dict[str, float]:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.log_files import LogFiles, LogFilesResult
    from mavsdk.plugins.mission_raw import MissionRaw
    from mavsdk.plugins.offboard import Offboard, PositionNedYaw
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry
    from pyulog import ULog

    vp = start_vehicle(run_dir=run_dir)
    out: dict[str, float] = {}
    try:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        sdk.add_any_connection(f"udpin://127.0.0.1:{vp.gcs_port}")
        system = sdk.first_autopilot(15.0)
        tel, action, off = Telemetry(system), Action(system), Offboard(system)
        param, mission, logs = Param(system), MissionRaw(system), LogFiles(system)
        _wait(tel.health_all_ok, 10.0)
        param.set_param_float("RTL_RETURN_ALT", 4.0)
        param.set_param_float("RTL_DESCEND_ALT", 3.0)
        pos = lambda: tel.position_velocity_ned().position  # noqa: E731
        off.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
        action.arm()
        off.start()
        _wait(lambda: abs(pos().down_m + 3.0) < 0.05 and abs(pos().north_m) < 0.05, 15.0)
        off.set_position_ned(PositionNedYaw(5.0, 0.0, -3.0, 0.0))
        t0, samples = time.monotonic(), []
        while time.monotonic() - t0 < 8.0:
            samples.append((time.monotonic() - t0, pos().north_m))
            time.sleep(0.02)
        outside = [t for t, n in samples if abs(n - 5.0) > 0.2]
        out["step_settle_s"] = max(outside) if outside else 0.0
        out["step_overshoot_pct"] = 100.0 * (max(n for _, n in samples) - 5.0) / 5.0
        off.stop()
        t0 = time.monotonic()
        action.return_to_launch()
        _wait(lambda: not tel.armed(), 60.0)
        out["return_s"] = time.monotonic() - t0
        out["return_touchdown_m"] = math.hypot(pos().north_m, pos().east_m)
        plan = mission.import_qgroundcontrol_mission(str(PLAN))
        mission.upload_geofence(plan.geofence_items)
        mission.upload_rally_points(plan.rally_items)
        mission.upload_mission(plan.mission_items)
        action.arm()
        t0 = time.monotonic()
        mission.start_mission()
        _wait(lambda: tel.in_air(), 10.0)
        _wait(lambda: not tel.armed(), 120.0)
        out["plan_s"] = time.monotonic() - t0
        out["plan_touchdown_m"] = math.hypot(pos().north_m, pos().east_m)
        entry = logs.get_entries()[-1]
        done, result = threading.Event(), {}

        def progress(res, _data, _ud) -> None:
            if res != LogFilesResult.NEXT:
                result["r"] = res
                done.set()
        target = run_dir / "downloaded.ulg"
        t0 = time.monotonic()
        logs.download_log_file_async(entry, str(target), progress)
        if not done.wait(30.0) or result["r"] != LogFilesResult.SUCCESS:
            raise RuntimeError(f"log download: {result}")
        out["log_download_s"] = time.monotonic() - t0
        out["log_bytes"] = float(entry.size_bytes)
        out["log_topics"] = float(len({d.name for d in ULog(str(target)).data_list}))
    finally:
        vp.stop()
        vp.log_file.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    runs = []
    for k in range(args.repeat):
        with tempfile.TemporaryDirectory() as d:
            runs.append(one_run(Path(d)))
        print(f"run {k + 1}: " + ", ".join(f"{name} {value:.2f}" for name, value in runs[-1].items()), flush=True)
    print(f"medians of {len(runs)} runs (range):")
    for name in runs[0]:
        values = [r[name] for r in runs]
        print(f"  {name:22s} {statistics.median(values):9.2f}  ({min(values):.2f}-{max(values):.2f})")


if __name__ == "__main__":
    main()
