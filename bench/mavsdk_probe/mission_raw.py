"""The mission_raw and geofence probes: raw MISSION_ITEM_INTs of every mission type (a mission, QGroundControl's
plan and its .plan import, fence and rally items) uploaded, downloaded item for item, flown and cleared; then the
Geofence plugin's polygons and circles, which PX4 stores as the same FENCE items."""
from __future__ import annotations

import json
import math
import time

from mavsdk import MavsdkError
from mavsdk.plugins.geofence import Circle, FenceType, GeofenceData, Point, Polygon
from mavsdk.plugins.mission_raw import MissionItem as RawItem
from mavsdk.plugins.mission_raw import MissionRawError

from .core import Ctx, dist_m, err, name_of, offset, probe

# MAVLink ids used in raw items
NAV_WAYPOINT, NAV_LOITER_TIME, NAV_RTL, NAV_TAKEOFF, DO_CHANGE_SPEED = 16, 19, 20, 22, 178
FENCE_POLY_IN, FENCE_POLY_OUT, FENCE_CIRCLE_IN, FENCE_CIRCLE_OUT, RALLY_POINT = 5001, 5002, 5003, 5004, 5100
FRAME_GLOBAL, FRAME_REL, FRAME_MISSION, FRAME_GLOBAL_INT, FRAME_REL_INT = 0, 3, 2, 5, 6
MT_MISSION, MT_FENCE, MT_RALLY = 0, 1, 2
# MAVSDK's equivalent frames: PX4 answers downloads in the _INT variant of what it stored
_FRAME_CLASS = {FRAME_GLOBAL: FRAME_GLOBAL_INT, FRAME_REL: FRAME_REL_INT}


# --- mission_raw ----------------------------------------------------------------------------------------------
def _raw(seq: int, command: int, frame: int, p: tuple = (0.0, 0.0, 0.0, 0.0), x: int = 0, y: int = 0, z: float = 0.0,
         mission_type: int = MT_MISSION) -> RawItem:
    return RawItem(seq=seq, frame=frame, command=command, current=int(seq == 0), autocontinue=1, param1=p[0],
                   param2=p[1], param3=p[2], param4=p[3], x=x, y=y, z=z, mission_type=mission_type)


def _e7(lat: float, lon: float) -> tuple[int, int]:
    return round(lat * 1e7), round(lon * 1e7)


def _raw_waypoints(c: Ctx, legs: list[tuple[float, float]]) -> list[RawItem]:
    h = c.home
    return [_raw(k, NAV_WAYPOINT, FRAME_REL_INT, (0.0, 1.0, 0.0, float("nan")),
                 *_e7(*offset(h.latitude_deg, h.longitude_deg, n, e)), 3.0) for k, (n, e) in enumerate(legs)]


def _qgc_plan(c: Ctx) -> list[RawItem]:
    """As QGroundControl uploads a plan to PX4: NAV_TAKEOFF first, waypoints, DO_CHANGE_SPEED, NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH last."""
    h = c.home
    nan = float("nan")
    home = _e7(h.latitude_deg, h.longitude_deg)
    w1 = _e7(*offset(h.latitude_deg, h.longitude_deg, 4.0, 0.0))
    w2 = _e7(*offset(h.latitude_deg, h.longitude_deg, 4.0, 4.0))
    return [_raw(0, NAV_TAKEOFF, FRAME_REL_INT, (0.0, 0.0, 0.0, nan), *home, 3.0),
            _raw(1, NAV_WAYPOINT, FRAME_REL_INT, (0.0, 0.0, 0.0, nan), *w1, 3.0),
            _raw(2, DO_CHANGE_SPEED, FRAME_MISSION, (1.0, 3.0, -1.0, 0.0)),
            _raw(3, NAV_WAYPOINT, FRAME_REL_INT, (0.0, 0.0, 0.0, nan), *w2, 3.0),
            _raw(4, NAV_LOITER_TIME, FRAME_REL_INT, (2.0, 0.0, 0.0, nan), *w2, 3.0),
            _raw(5, NAV_RTL, FRAME_MISSION)]


def _same_float(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) < 1e-3


def _compare_raw(c: Ctx, up: list[RawItem], down: list[RawItem], what: str, params: int = 4) -> None:
    c.check(len(down) == len(up), f"{len(down)} {what} items back, not {len(up)}")
    for a, b in zip(up, down):
        fields_ok = (a.command == b.command and _FRAME_CLASS.get(a.frame, a.frame) == _FRAME_CLASS.get(b.frame, b.frame)
                     and a.x == b.x and a.y == b.y and a.seq == b.seq
                     and all(_same_float(getattr(a, f"param{i}"), getattr(b, f"param{i}")) for i in range(1, params + 1)))
        if a.command not in (FENCE_POLY_IN, FENCE_POLY_OUT, FENCE_CIRCLE_IN, FENCE_CIRCLE_OUT, DO_CHANGE_SPEED, NAV_RTL):
            fields_ok = fields_ok and _same_float(a.z, b.z)
        c.check(fields_ok, f"{what} item {a.seq} differs: sent {a}, got {b}")


@probe("mission_raw.download_mission")
def _(c: Ctx):
    """mission_raw.download_mission(): exactly the items uploaded (command, frame, params, x, y, z)."""
    up = _raw_waypoints(c, [(0, 0), (5, 0), (5, 5)])
    c.raw.upload_mission(up)
    _compare_raw(c, up, c.raw.download_mission(), "mission")
    return "3 items identical"


@probe("mission_raw.upload_qgc_plan")
def _(c: Ctx):
    """mission_raw.upload_mission(a QGC-style plan: NAV_TAKEOFF, NAV_WAYPOINT, DO_CHANGE_SPEED, NAV_WAYPOINT,
    NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH): PX4 accepts all six."""
    c.raw.upload_mission(_qgc_plan(c))
    return "6 items accepted"


@probe("mission_raw.download_qgc_plan")
def _(c: Ctx):
    """mission_raw.download_mission() after the QGC-style plan: the six items back unchanged."""
    up = _qgc_plan(c)
    c.raw.upload_mission(up)
    _compare_raw(c, up, c.raw.download_mission(), "mission")
    return "6 items identical"


@probe("mission_raw.import_qgroundcontrol_mission")
def _(c: Ctx):
    """mission_raw.import_qgroundcontrol_mission_from_string(a .plan with mission, geofence and rally point), then
    upload_mission of its mission items: PX4 accepts them."""
    h = c.home
    w = offset(h.latitude_deg, h.longitude_deg, 4.0, 0.0)
    corners = [list(offset(h.latitude_deg, h.longitude_deg, n, e)) for n, e in ((30, 30), (30, -30), (-30, -30),
                                                                                  (-30, 30))]
    item = lambda jid, cmd, frame, params: {"type": "SimpleItem", "autoContinue": True, "command": cmd,  # noqa: E731
                                            "doJumpId": jid, "frame": frame, "params": params}
    plan = {"fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 5, "hoverSpeed": 3,
                        "plannedHomePosition": [h.latitude_deg, h.longitude_deg, h.absolute_altitude_m],
                        "items": [item(1, NAV_TAKEOFF, FRAME_REL, [0, 0, 0, None, h.latitude_deg, h.longitude_deg, 3]),
                                  item(2, NAV_WAYPOINT, FRAME_REL, [0, 0, 0, None, w[0], w[1], 3]),
                                  item(3, NAV_RTL, FRAME_MISSION, [0, 0, 0, 0, 0, 0, 0])]},
            "geoFence": {"version": 2, "circles": [], "polygons": [{"inclusion": True, "polygon": corners, "version": 1}]},
            "rallyPoints": {"version": 2, "points": [[w[0], w[1], 10]]}}
    data = c.raw.import_qgroundcontrol_mission_from_string(json.dumps(plan))
    c.check(len(data.mission_items) == 3 and len(data.geofence_items) == 4 and len(data.rally_items) == 1,
            f"imported {len(data.mission_items)}/{len(data.geofence_items)}/{len(data.rally_items)} items")
    c.raw.upload_mission(data.mission_items)
    return "imported 3 mission / 4 fence / 1 rally items; mission accepted"


@probe("mission_raw.start_mission", timeout=30)
def _(c: Ctx):
    """mission_raw.start_mission() of the QGC-style plan, armed at home (RTL_RETURN_ALT 5, RTL_DESCEND_ALT 3): takes off,
    flies the waypoints, loiters 2 s, returns, lands at home and disarms; is_mission_finished() True."""
    c.set_params(RTL_RETURN_ALT=5.0, RTL_DESCEND_ALT=3.0, RTL_LAND_DELAY=0.0)
    c.raw.upload_mission(_qgc_plan(c))
    c.arm()
    t0 = time.monotonic()
    c.raw.start_mission()
    c.wait(lambda: c.mode() == "MISSION", 3, "MISSION")
    c.wait(lambda: c.tel.in_air(), 5, "takeoff")
    c.wait(lambda: c.landed() and not c.tel.armed(), 24, "return, landing and disarm")
    d = c.from_home()
    c.check(d < 2.0, f"landed {d:.1f} m from home")
    return f"flown, landed {d:.2f} m from home in {time.monotonic() - t0:.1f} s"


@probe("mission_raw.set_current_mission_item")
def _(c: Ctx):
    """mission_raw.set_current_mission_item(2): accepted; MISSION_CURRENT reports seq 2."""
    c.raw.upload_mission(_raw_waypoints(c, [(0, 0), (4, 0), (4, 4)]))
    c.raw.set_current_mission_item(2)
    c.wait(lambda: c.raw.mission_progress().current == 2, 3, "mission progress current 2")
    return f"progress {c.raw.mission_progress().current}/{c.raw.mission_progress().total}"


@probe("mission_raw.clear_mission")
def _(c: Ctx):
    """mission_raw.clear_mission(): accepted; download_mission() then returns no items."""
    c.raw.upload_mission(_raw_waypoints(c, [(0, 0), (4, 0)]))
    c.raw.clear_mission()
    try:
        n = len(c.raw.download_mission())
    except MissionRawError as e:
        c.check(e.result.name == "NO_MISSION_AVAILABLE", err(e))
        n = 0
    c.check(n == 0, f"{n} items left")
    return "cleared"


def _raw_fence(c: Ctx) -> list[RawItem]:
    """An inclusion square of 60 m around home and an exclusion circle of 5 m 40 m east, as fence items."""
    h = c.home
    corners = [_e7(*offset(h.latitude_deg, h.longitude_deg, n, e)) for n, e in ((30, 30), (30, -30), (-30, -30),
                                                                                 (-30, 30))]
    items = [_raw(k, FENCE_POLY_IN, FRAME_GLOBAL_INT, (4.0, 0.0, 0.0, 0.0), *xy, 0.0, MT_FENCE)
             for k, xy in enumerate(corners)]
    items.append(_raw(4, FENCE_CIRCLE_OUT, FRAME_GLOBAL_INT, (5.0, 0.0, 0.0, 0.0),
                      *_e7(*offset(h.latitude_deg, h.longitude_deg, 0, 40)), 0.0, MT_FENCE))
    return items


def _raw_rally(c: Ctx) -> list[RawItem]:
    h = c.home
    return [_raw(k, RALLY_POINT, FRAME_REL_INT, (0.0, 0.0, 0.0, 0.0), *_e7(*offset(h.latitude_deg, h.longitude_deg,
                                                                                   n, e)), 10.0, MT_RALLY)
            for k, (n, e) in enumerate(((10, 0), (0, -10)))]


def _clear_fence_and_rally(c: Ctx) -> None:
    for fn in (lambda: c.geofence.clear_geofence(), lambda: c.raw.upload_rally_points([])):
        try:
            fn()
        except Exception:  # noqa: BLE001
            pass


@probe("mission_raw.upload_geofence")
def _(c: Ctx):
    """mission_raw.upload_geofence(inclusion polygon around home + exclusion circle, mission type FENCE): accepted."""
    try:
        c.raw.upload_geofence(_raw_fence(c))
    finally:
        _clear_fence_and_rally(c)
    return "5 fence items accepted"


@probe("mission_raw.download_geofence")
def _(c: Ctx):
    """mission_raw.download_geofence() after an upload: the fence items back unchanged."""
    up = _raw_fence(c)
    try:
        c.raw.upload_geofence(up)
        _compare_raw(c, up, c.raw.download_geofence(), "fence", params=1)
    finally:
        _clear_fence_and_rally(c)
    return "5 fence items identical"


@probe("mission_raw.upload_rally_points")
def _(c: Ctx):
    """mission_raw.upload_rally_points(2 NAV_RALLY_POINTs, mission type RALLY): accepted."""
    try:
        c.raw.upload_rally_points(_raw_rally(c))
    finally:
        _clear_fence_and_rally(c)
    return "2 rally points accepted"


@probe("mission_raw.download_rallypoints")
def _(c: Ctx):
    """mission_raw.download_rallypoints() after an upload: the rally points back unchanged."""
    up = _raw_rally(c)
    try:
        c.raw.upload_rally_points(up)
        _compare_raw(c, up, c.raw.download_rallypoints(), "rally", params=0)
    finally:
        _clear_fence_and_rally(c)
    return "2 rally points identical"


# --- geofence -------------------------------------------------------------------------------------------------
def _square(c: Ctx, north: float, east: float, half: float) -> list[Point]:
    h = c.home
    return [Point(*offset(h.latitude_deg, h.longitude_deg, north + dn, east + de))
            for dn, de in ((half, half), (half, -half), (-half, -half), (-half, half))]


def _fence_upload(c: Ctx, data: GeofenceData, what: str) -> str:
    try:
        c.geofence.upload_geofence(data)
    finally:
        _clear_fence_and_rally(c)
    return f"{what} accepted"


@probe("geofence.upload_polygon_inclusion")
def _(c: Ctx):
    """geofence.upload_geofence(an inclusion polygon of 60 m around home): accepted."""
    return _fence_upload(c, GeofenceData([Polygon(_square(c, 0, 0, 30), FenceType.INCLUSION)], []), "inclusion polygon")


@probe("geofence.upload_polygon_exclusion")
def _(c: Ctx):
    """geofence.upload_geofence(an exclusion polygon 50 m north): accepted."""
    return _fence_upload(c, GeofenceData([Polygon(_square(c, 50, 0, 5), FenceType.EXCLUSION)], []), "exclusion polygon")


@probe("geofence.upload_circles")
def _(c: Ctx):
    """geofence.upload_geofence(an inclusion circle of 50 m at home + an exclusion circle of 5 m 30 m east):
    accepted (PX4 supports circular fences)."""
    h = c.home
    circles = [Circle(Point(h.latitude_deg, h.longitude_deg), 50.0, FenceType.INCLUSION),
               Circle(Point(*offset(h.latitude_deg, h.longitude_deg, 0, 30)), 5.0, FenceType.EXCLUSION)]
    return _fence_upload(c, GeofenceData([], circles), "2 circles")


@probe("geofence.download_geofence")
def _(c: Ctx):
    """geofence.download_geofence() after uploading a polygon and a circle: both back (vertices, radius, type)."""
    h = c.home
    poly = Polygon(_square(c, 0, 0, 30), FenceType.INCLUSION)
    circ = Circle(Point(*offset(h.latitude_deg, h.longitude_deg, 0, 30)), 5.0, FenceType.EXCLUSION)
    try:
        c.geofence.upload_geofence(GeofenceData([poly], [circ]))
        d = c.geofence.download_geofence()
    finally:
        _clear_fence_and_rally(c)
    c.check(len(d.polygons) == 1 and len(d.circles) == 1, f"{len(d.polygons)} polygons, {len(d.circles)} circles back")
    p, ci = d.polygons[0], d.circles[0]
    c.check(len(p.points) == 4 and name_of(p.fence_type) == "INCLUSION"
            and all(dist_m(a.latitude_deg, a.longitude_deg, b.latitude_deg, b.longitude_deg) < 0.05
                    for a, b in zip(poly.points, p.points)), "polygon differs")
    c.check(abs(ci.radius - 5.0) < 0.01 and name_of(ci.fence_type) == "EXCLUSION", f"circle differs: {ci}")
    return "polygon and circle identical"


@probe("geofence.clear_geofence")
def _(c: Ctx):
    """geofence.clear_geofence(): accepted (MISSION_CLEAR_ALL, type FENCE); a download then finds no fence."""
    c.geofence.clear_geofence()
    try:
        d = c.geofence.download_geofence()
        n = len(d.polygons) + len(d.circles)
    except MavsdkError:
        n = 0
    c.check(n == 0, f"{n} fences left")
    return "cleared"
