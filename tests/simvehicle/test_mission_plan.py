"""Missions, geofences and rally points as PX4 plans them, with a pymavlink client uploading what QGroundControl
uploads from a .plan file (in-process vehicle, fake clock): a plan with TAKEOFF first and RTL last flies to
touchdown at home; NAV_LAND, DO_JUMP and NAV_DELAY; the fence enforced by GF_ACTION."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import Px4Mode, mavlink2

from .inproc import WAKE_S, InProcessVehicle, command, set_param
from .mission_client import download, upload
from .qgc_plan import plan_items

M = mavlink2
PLAN = Path(__file__).parent / "data" / "qgc_square.plan"
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=1)
    yield ip
    ip.close()


def local(v: InProcessVehicle) -> np.ndarray:
    return v.vehicle.body.p - v.vehicle.spawn


def item(v: InProcessVehicle, seq: int, command: int, east: float = 0.0, north: float = 0.0, up: float = 3.0,
         params=(0.0, 1.0, 0.0, math.nan), frame: int = REL) -> dict:
    lat, lon, _ = enu_offset_to_geodetic(v.vehicle.spawn + np.array([east, north, 0.0]), v.scenario.home.lat_deg,
                                         v.scenario.home.lon_deg, 0.0)
    return dict(seq=seq, frame=frame, command=command, current=int(seq == 0), autocontinue=1, param1=params[0],
                param2=params[1], param3=params[2], param4=params[3], x=round(lat * 1e7), y=round(lon * 1e7), z=up,
                mission_type=M.MAV_MISSION_TYPE_MISSION)


def fly_until_disarmed(v: InProcessVehicle, seconds: float) -> tuple[list, list]:
    msgs, modes = [], []
    for _ in range(round(seconds / WAKE_S)):
        v.step()
        msgs.extend(v.inbox)
        v.inbox.clear()
        if not v.vehicle.fsm.armed:
            break
        if not modes or modes[-1] != v.vehicle.fsm.mode:
            modes.append(v.vehicle.fsm.mode)
    return msgs, modes


def test_a_qgroundcontrol_plan_flies_takeoff_to_rtl_and_lands_at_home(v: InProcessVehicle) -> None:
    lists = plan_items(PLAN)
    for kind in (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        assert upload(v, lists[kind], kind).type == M.MAV_MISSION_ACCEPTED
        back = download(v, kind)
        assert [(m.command, m.x, m.y) for m in back] == [(i["command"], i["x"], i["y"]) for i in lists[kind]]
    set_param(v, "RTL_RETURN_ALT", 5.0)
    set_param(v, "RTL_DESCEND_ALT", 3.0)
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    msgs, modes = fly_until_disarmed(v, 90.0)
    reached = [m.seq for m in msgs if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [0, 2, 3, 4, 6]  # TAKEOFF, the waypoints and the loiter; not the DO items
    assert modes == [Px4Mode.MISSION, Px4Mode.RTL]
    texts = [m.text for m in msgs if m.get_type() == "STATUSTEXT"]
    assert not any("Geofence" in t for t in texts)  # the plan stays inside its own fence
    assert not v.vehicle.fsm.armed and v.vehicle.fsm.landed
    assert math.hypot(*local(v)[:2]) < 1.0  # touched down within 1 m of home


def test_a_land_item_lands_disarms_and_completes_the_mission(v: InProcessVehicle) -> None:
    items = [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0), item(v, 1, M.MAV_CMD_NAV_WAYPOINT, east=3.0, up=2.0),
             item(v, 2, M.MAV_CMD_NAV_LAND, east=3.0, north=2.0, up=0.0)]
    assert upload(v, items).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    msgs, modes = fly_until_disarmed(v, 40.0)
    assert modes == [Px4Mode.MISSION] and not v.vehicle.fsm.armed
    np.testing.assert_allclose(local(v)[:2], [3.0, 2.0], atol=0.5)
    states = [m.mission_state for m in v.run(1.5) if m.get_type() == "MISSION_CURRENT"]
    assert states and states[-1] == M.MISSION_STATE_COMPLETE
    assert any(m.get_type() == "EXTENDED_SYS_STATE" and m.landed_state == M.MAV_LANDED_STATE_LANDING for m in msgs)


def test_do_jump_repeats_and_delay_waits(v: InProcessVehicle) -> None:
    jump = dict(item(v, 3, M.MAV_CMD_DO_JUMP, params=(1.0, 1.0, 0.0, 0.0), frame=M.MAV_FRAME_MISSION), x=0, y=0, z=0.0)
    delay = dict(item(v, 4, M.MAV_CMD_NAV_DELAY, params=(1.5, -1.0, -1.0, -1.0), frame=M.MAV_FRAME_MISSION), x=0, y=0,
                 z=0.0)
    items = [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0), item(v, 1, M.MAV_CMD_NAV_WAYPOINT, east=2.0, up=2.0),
             item(v, 2, M.MAV_CMD_NAV_WAYPOINT, east=2.0, north=2.0, up=2.0), jump, delay,
             item(v, 5, M.MAV_CMD_NAV_WAYPOINT, up=2.0)]
    assert upload(v, items).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    seen, currents = [], []
    for m in v.run(40.0):
        if m.get_type() == "MISSION_ITEM_REACHED":
            seen.append(m.seq)
        elif m.get_type() == "MISSION_CURRENT":
            currents.append(m.seq)
    assert seen == [0, 1, 2, 1, 2, 5]  # the jump back once, then on
    assert 4 in currents  # the delay was the current item for a while


def test_a_breach_of_the_uploaded_fence_holds_and_says_so(v: InProcessVehicle) -> None:
    lat0, lon0 = v.vehicle.context.identity.home_lat_deg, v.vehicle.context.identity.home_lon_deg
    d = 4.0 / 111_111  # a circle of 4 m around home: the mission leaves it
    fence = [dict(seq=0, frame=M.MAV_FRAME_GLOBAL, command=M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, current=0,
                  autocontinue=1, param1=4.0, param2=0, param3=0, param4=0, x=round(lat0 * 1e7), y=round(lon0 * 1e7),
                  z=0.0, mission_type=M.MAV_MISSION_TYPE_FENCE)]
    assert upload(v, fence, M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_ACCEPTED
    assert d > 0
    assert upload(v, [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0),
                      item(v, 1, M.MAV_CMD_NAV_WAYPOINT, east=10.0, up=2.0)]).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    texts = [m.text for m in v.run(12.0) if m.get_type() == "STATUSTEXT"]
    assert any("Geofence violated: outside the inclusion zones" in t for t in texts)
    assert v.vehicle.fsm.mode == Px4Mode.HOLD and v.vehicle.fsm.failsafe  # GF_ACTION 2: Hold
    assert 3.0 < math.hypot(*local(v)[:2]) < 4.5  # GF_PREDICT: it brakes to a stop inside the 4 m circle


def test_gf_action_return_and_the_max_distance_fence(v: InProcessVehicle) -> None:
    set_param(v, "GF_ACTION", 3, M.MAV_PARAM_TYPE_INT32)
    set_param(v, "GF_MAX_HOR_DIST", 6.0)
    set_param(v, "RTL_RETURN_ALT", 3.0)
    set_param(v, "RTL_DESCEND_ALT", 2.0)
    assert upload(v, [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0),
                      item(v, 1, M.MAV_CMD_NAV_WAYPOINT, north=15.0, up=2.0)]).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    msgs, modes = fly_until_disarmed(v, 60.0)
    assert modes == [Px4Mode.MISSION, Px4Mode.RTL]
    assert any("more than 6 m from home" in m.text for m in msgs if m.get_type() == "STATUSTEXT")
    assert math.hypot(*local(v)[:2]) < 1.0 and not v.vehicle.fsm.armed


def test_fence_and_rally_lists_round_trip_and_clear_all_empties_them(v: InProcessVehicle) -> None:
    lists = plan_items(PLAN)
    for kind in (M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY):
        assert upload(v, lists[kind], kind).type == M.MAV_MISSION_ACCEPTED
    assert len(download(v, M.MAV_MISSION_TYPE_FENCE)) == 5 and len(download(v, M.MAV_MISSION_TYPE_RALLY)) == 1
    bad = [dict(lists[M.MAV_MISSION_TYPE_FENCE][0], param1=2.0)]  # a polygon of two vertices
    assert upload(v, bad, M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_INVALID_PARAM1
    v.send(v.mav.mission_clear_all_encode(1, 1, M.MAV_MISSION_TYPE_ALL))
    assert v.wait_for("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert download(v, M.MAV_MISSION_TYPE_FENCE) == [] and download(v, M.MAV_MISSION_TYPE_RALLY) == []


def test_return_goes_to_the_closest_rally_point(v: InProcessVehicle) -> None:
    rally = [dict(item(v, 0, M.MAV_CMD_NAV_RALLY_POINT, east=12.0, north=0.0, up=3.0), current=0,
                  mission_type=M.MAV_MISSION_TYPE_RALLY)]
    assert upload(v, rally, M.MAV_MISSION_TYPE_RALLY).type == M.MAV_MISSION_ACCEPTED
    set_param(v, "RTL_RETURN_ALT", 3.0)
    set_param(v, "RTL_DESCEND_ALT", 2.0)
    assert upload(v, [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0), item(v, 1, M.MAV_CMD_NAV_WAYPOINT, east=10.0, up=2.0),
                      item(v, 2, M.MAV_CMD_NAV_RETURN_TO_LAUNCH, params=(0, 0, 0, 0), up=0.0,
                           frame=M.MAV_FRAME_MISSION)]).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    fly_until_disarmed(v, 60.0)
    np.testing.assert_allclose(local(v)[:2], [12.0, 0.0], atol=1.0)  # the rally point, 2 m away, not home (10 m)


def test_a_fence_polygon_must_be_its_count_of_vertices_in_a_row(v: InProcessVehicle) -> None:
    fence = plan_items(PLAN)[M.MAV_MISSION_TYPE_FENCE]  # a polygon of 4, then an exclusion circle
    short = [dict(it, param1=5.0) if it["command"] == M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION else it
             for it in fence]  # says 5: would take the circle as its 5th vertex
    assert upload(v, short, M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_INVALID_SEQUENCE
    assert v.vehicle.missions.fence == ()


def test_a_float_item_without_a_latitude_is_refused_and_a_landed_mission_starts_over(v: InProcessVehicle) -> None:
    v.send(v.mav.mission_count_encode(1, 1, 1, 0))
    v.wait_for("MISSION_REQUEST_INT")
    v.send(v.mav.mission_item_encode(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 1, 1,
                                     0.0, 1.0, 0.0, math.nan, math.nan, 8.5456, 3.0, 0))
    assert v.wait_for("MISSION_ACK").type == M.MAV_MISSION_INVALID_PARAM5_X
    items = [item(v, 0, M.MAV_CMD_NAV_TAKEOFF, up=2.0), item(v, 1, M.MAV_CMD_NAV_LAND, east=1.0, up=0.0)]
    assert upload(v, items).type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED
    fly_until_disarmed(v, 30.0)
    assert not v.vehicle.fsm.armed and v.vehicle.missions.current == 0  # PX4 resets a mission that landed
