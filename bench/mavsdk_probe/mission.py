"""The mission probes: the Mission plugin's plans (MissionItem, MissionPlan) uploaded, downloaded, cleared, refused
when there is none, the current item, the RTL item MAVSDK appends, and flown (start, pause, resume)."""
from __future__ import annotations

import math
import time

from mavsdk.plugins.mission import MissionError, MissionItem, MissionPlan, MissionResult

from .core import Ctx, dist_m, err, expect_refusal, offset, probe


def _wp(lat: float, lon: float, alt: float = 3.0, speed: float | None = None, yaw: float | None = None,
        fly_through: bool = False) -> MissionItem:
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt, speed_m_s=speed,
                       is_fly_through=fly_through, acceptance_radius_m=1.0, yaw_deg=yaw,
                       camera_action=MissionItem.CameraAction.NONE, vehicle_action=MissionItem.VehicleAction.NONE)


def _plan(c: Ctx, legs: list[tuple[float, float]], **kw) -> MissionPlan:
    h = c.home
    return MissionPlan([_wp(*offset(h.latitude_deg, h.longitude_deg, n, e), **kw) for n, e in legs])


@probe("mission.upload_mission")
def _(c: Ctx):
    """mission.upload_mission(3 waypoints with speed): accepted (MISSION_ACK ACCEPTED)."""
    c.mission.upload_mission(_plan(c, [(0, 0), (5, 0), (5, 5)], speed=3.0))
    return "accepted"


@probe("mission.download_mission")
def _(c: Ctx):
    """mission.download_mission(): the plan just uploaded, item for item (position, altitude, speed, yaw, acceptance
    radius, fly-through)."""
    up = _plan(c, [(0, 0), (6, 0), (6, 6)], speed=3.0, yaw=90.0)
    c.mission.upload_mission(up)
    down = c.mission.download_mission()
    c.check(len(down.mission_items) == len(up.mission_items), f"{len(down.mission_items)} items back, not 3")
    for k, (a, b) in enumerate(zip(up.mission_items, down.mission_items)):
        same = (abs(a.latitude_deg - b.latitude_deg) < 2e-7 and abs(a.longitude_deg - b.longitude_deg) < 2e-7
                and abs(a.relative_altitude_m - b.relative_altitude_m) < 0.01
                and abs(a.speed_m_s - b.speed_m_s) < 0.01 and abs(a.yaw_deg - b.yaw_deg) < 0.01
                and abs(a.acceptance_radius_m - b.acceptance_radius_m) < 0.01 and a.is_fly_through == b.is_fly_through)
        c.check(same, f"item {k} differs: sent {a}, got {b}")
    return "3 items identical"


@probe("mission.clear_mission")
def _(c: Ctx):
    """mission.clear_mission(): accepted; a download then finds no mission."""
    c.mission.upload_mission(_plan(c, [(0, 0), (4, 0)]))
    c.mission.clear_mission()
    try:
        n = len(c.mission.download_mission().mission_items)
    except MissionError as e:
        c.check(e.result == MissionResult.NO_MISSION_AVAILABLE, err(e))
        n = 0
    c.check(n == 0, f"{n} items left")
    return "cleared, download empty"


@probe("mission.start_without_mission")
def _(c: Ctx):
    """mission.start_mission() with no mission on the vehicle: PX4 refuses the switch to MISSION (no valid mission):
    DENIED, mode unchanged."""
    c.mission.clear_mission()
    e = expect_refusal(c.mission.start_mission, ok=(MissionResult.DENIED,))
    c.sleep(0.3)
    c.check(c.mode() != "MISSION", c.state())
    return err(e)


@probe("mission.set_current_mission_item")
def _(c: Ctx):
    """mission.set_current_mission_item(2) on the ground: accepted (MISSION_SET_CURRENT answered by MISSION_CURRENT
    seq 2), progress current 2 of 3."""
    c.mission.upload_mission(_plan(c, [(0, 0), (4, 0), (4, 4)]))
    c.mission.set_current_mission_item(2)
    c.wait(lambda: c.mission.mission_progress().current == 2, 3, "mission progress current 2")
    p = c.mission.mission_progress()
    c.check(p.total == 3, f"progress {p.current}/{p.total}")
    return f"progress {p.current}/{p.total}"


@probe("mission.return_to_launch_after_mission")
def _(c: Ctx):
    """mission.set_return_to_launch_after_mission(True): MAVSDK appends NAV_RETURN_TO_LAUNCH, PX4 accepts the upload,
    and the download brings it back (get_return_to_launch_after_mission() True)."""
    try:
        c.mission.set_return_to_launch_after_mission(True)
        c.check(c.mission.get_return_to_launch_after_mission() is True, "get() False after set(True)")
        c.mission.upload_mission(_plan(c, [(0, 0), (4, 0)]))
        c.mission.set_return_to_launch_after_mission(False)
        c.mission.download_mission()
        c.check(c.mission.get_return_to_launch_after_mission() is True, "no RTL item in the downloaded mission")
    finally:
        c.mission.set_return_to_launch_after_mission(False)
    return "RTL item uploaded and downloaded"


@probe("mission.start_mission", timeout=30)
def _(c: Ctx):
    """mission.start_mission() armed on the ground, 2 waypoints at 3 m (home, 6 m north, 3 m/s): flight mode MISSION,
    takes off, flies both (MISSION_ITEM_REACHED), is_mission_finished() False before, True after, then loiters at the last one in
    MISSION."""
    h = c.home
    last = offset(h.latitude_deg, h.longitude_deg, 6.0, 0.0)
    c.mission.upload_mission(_plan(c, [(0, 0), (6, 0)], speed=3.0))
    c.check(c.mission.is_mission_finished() is False, "is_mission_finished() True before the start")
    progress = []
    sub = c.mission.subscribe_mission_progress(lambda p, _ud: progress.append((p.current, p.total)))
    try:
        c.arm()
        t0 = time.monotonic()
        c.mission.start_mission()
        c.wait(lambda: c.mode() == "MISSION", 3, "MISSION")
        c.wait(c.mission.is_mission_finished, 25, "is_mission_finished() True")
    finally:
        c.mission.unsubscribe_mission_progress(sub)
    q = c.tel.position()
    d = dist_m(*last, q.latitude_deg, q.longitude_deg)
    c.check(c.tel.in_air() and d < 1.5 and c.mode() == "MISSION", f"{d:.1f} m from the last waypoint ({c.state()})")
    return f"finished in {time.monotonic() - t0:.1f} s, progress {progress}, {d:.2f} m from the last waypoint"


@probe("mission.pause_mission", timeout=30)
def _(c: Ctx):
    """mission.pause_mission() while flying to a waypoint: flight mode HOLD, the vehicle stops; start_mission() again
    resumes (MISSION, moving on toward the same waypoint)."""
    c.mission.upload_mission(_plan(c, [(0, 0), (20, 0)]))
    c.arm()
    c.mission.start_mission()

    def speed():
        v = c.tel.velocity_ned()
        return math.hypot(v.north_m_s, v.east_m_s)
    c.wait(lambda: c.mode() == "MISSION" and c.mission.mission_progress().current == 1 and speed() > 1.0
           and c.ned().position.north_m > 4.0, 15, "flight toward waypoint 1 (current 1), past 4 m north")
    c.mission.pause_mission()
    c.wait(lambda: c.mode() == "HOLD", 2, "HOLD")
    c.wait(lambda: speed() < 0.3, 5, "stop in HOLD")
    p0 = c.ned().position
    c.sleep(1.0)
    p1 = c.ned().position
    c.check(math.hypot(p1.north_m - p0.north_m, p1.east_m - p0.east_m) < 0.5, "drifts in HOLD")
    c.mission.start_mission()
    c.wait(lambda: c.mode() == "MISSION" and speed() > 0.5, 5, "resumed flight in MISSION")
    c.sleep(1.5)
    v, after = c.tel.velocity_ned(), c.mission.mission_progress().current
    c.check(after == 1 and v.north_m_s > 0.5, f"after resuming: current item {after}, {v}")
    return f"stopped at {p1.north_m:.1f} m north, resumed toward item 1"
