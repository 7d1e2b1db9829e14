"""The mission protocol and MISSION mode with a pymavlink client that follows MAVSDK's sequence (fake clock)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import Px4Mode, mavlink2

from .inproc import InProcessVehicle
from .mission_client import download, upload

M = mavlink2
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=1)
    yield ip
    ip.close()


def _waypoints(v: InProcessVehicle, offsets) -> list:
    ident = v.vehicle.context.identity
    items = []
    for k, (e, n, up) in enumerate(offsets):
        lat, lon, _ = enu_offset_to_geodetic(np.array([e, n, 0.0]), ident.home_lat_deg, ident.home_lon_deg, 0.0)
        items.append(dict(seq=k, frame=REL, command=M.MAV_CMD_NAV_WAYPOINT, current=int(k == 0), autocontinue=1,
                          param1=0.5, param2=1.0, param3=0.0, param4=math.nan, x=round(lat * 1e7),
                          y=round(lon * 1e7), z=up, mission_type=M.MAV_MISSION_TYPE_MISSION))
    return items


def _command(v: InProcessVehicle, cmd: int, *p: float) -> int:
    params = list(p) + [math.nan] * (7 - len(p))
    v.send(v.mav.command_long_encode(1, 1, cmd, 0, *params))
    return v.wait_for("COMMAND_ACK", lambda m: m.command == cmd).result


SQUARE = [(0.0, 0.0, 3.0), (5.0, 0.0, 3.0), (5.0, 5.0, 4.0), (0.0, 5.0, 4.0), (0.0, 0.0, 3.0)]


def test_five_waypoints_round_trip_then_fly_in_mission_mode(v: InProcessVehicle) -> None:
    items = _waypoints(v, SQUARE)
    assert upload(v, items).type == M.MAV_MISSION_ACCEPTED
    back = download(v)
    assert [(m.seq, m.frame, m.command, m.x, m.y, m.z) for m in back] == [
        (i["seq"], REL, M.MAV_CMD_NAV_WAYPOINT, i["x"], i["y"], i["z"]) for i in items]
    assert back[0].current == 1 and not any(m.current for m in back[1:])
    assert _command(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    main, sub = Px4Mode.MISSION.value
    assert _command(v, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub) == M.MAV_RESULT_ACCEPTED
    reached, currents = [], []
    for m in v.run(25.0):
        if m.get_type() == "MISSION_ITEM_REACHED":
            reached.append(m.seq)
        elif m.get_type() == "MISSION_CURRENT":
            currents.append((m.seq, m.total, m.mission_state))
    assert reached == [0, 1, 2, 3, 4]
    assert currents[-1] == (4, 5, M.MISSION_STATE_COMPLETE)
    assert any(state == M.MISSION_STATE_ACTIVE for _, _, state in currents)
    hb = v.wait_for("HEARTBEAT")
    assert hb.custom_mode == Px4Mode.MISSION.custom_mode
    body = v.vehicle.body
    np.testing.assert_allclose(body.p - np.array(v.vehicle.agent.spawn_m), [0.0, 0.0, 3.0], atol=0.8)


def test_mission_start_arms_and_flies_from_the_given_item(v: InProcessVehicle) -> None:
    assert _command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_DENIED  # no mission yet
    assert upload(v, _waypoints(v, SQUARE[:2])).type == M.MAV_MISSION_ACCEPTED
    assert _command(v, M.MAV_CMD_MISSION_START, 1, 1) == M.MAV_RESULT_ACCEPTED
    assert v.vehicle.fsm.armed and v.vehicle.fsm.mode == Px4Mode.MISSION
    reached = [m.seq for m in v.run(12.0) if m.get_type() == "MISSION_ITEM_REACHED"]
    assert reached == [1]


@pytest.mark.parametrize("change, result", [
    (dict(command=M.MAV_CMD_NAV_VTOL_TAKEOFF), M.MAV_MISSION_UNSUPPORTED),
    (dict(command=M.MAV_CMD_NAV_FOLLOW), M.MAV_MISSION_UNSUPPORTED),
    (dict(frame=M.MAV_FRAME_LOCAL_NED), M.MAV_MISSION_UNSUPPORTED_FRAME),
    (dict(param1=math.nan), M.MAV_MISSION_INVALID_PARAM1),
    (dict(z=math.inf), M.MAV_MISSION_INVALID_PARAM7),
])
def test_what_the_vehicle_cannot_fly_is_refused_with_a_clear_ack(v: InProcessVehicle, change, result) -> None:
    items = _waypoints(v, SQUARE[:3])
    items[1].update(change)
    assert upload(v, items).type == result
    assert v.vehicle.missions.items == ()  # nothing stored
    text = [m.text for m in v.run(0.05) if m.get_type() == "STATUSTEXT"]
    assert any("Mission refused" in t for t in text)


def test_speed_items_clear_fence_and_set_current(v: InProcessVehicle) -> None:
    items = _waypoints(v, SQUARE[:2])
    speed = dict(seq=1, frame=M.MAV_FRAME_MISSION, command=M.MAV_CMD_DO_CHANGE_SPEED, current=0, autocontinue=1,
                 param1=1.0, param2=2.0, param3=-1.0, param4=0.0, x=0, y=0, z=math.nan, mission_type=0)
    items = [items[0], speed, dict(items[1], seq=2)]
    assert upload(v, items).type == M.MAV_MISSION_ACCEPTED
    assert len(download(v)) == 3
    v.send(v.mav.mission_set_current_encode(1, 1, 2))
    v.run(0.02)
    assert v.vehicle.missions.current == 2
    fence = _waypoints(v, SQUARE[:1])
    assert upload(v, [dict(fence[0], mission_type=1)], M.MAV_MISSION_TYPE_FENCE).type == M.MAV_MISSION_UNSUPPORTED
    v.send(v.mav.mission_clear_all_encode(1, 1, M.MAV_MISSION_TYPE_ALL))
    assert v.wait_for("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert v.vehicle.missions.items == ()
    main, sub = Px4Mode.MISSION.value
    assert _command(v, M.MAV_CMD_DO_SET_MODE, 1, main, sub) == M.MAV_RESULT_TEMPORARILY_REJECTED


def test_an_upload_re_requests_and_times_out(v: InProcessVehicle) -> None:
    v.send(v.mav.mission_count_encode(1, 1, 2, 0))
    requests = [m for m in v.run(1.0) if m.get_type() == "MISSION_REQUEST_INT"]
    assert 3 <= len(requests) <= 5 and all(m.seq == 0 for m in requests)  # every MAV_MIS_RETRY_T = 0.25 s
    texts = [m.text for m in v.run(4.5) if m.get_type() == "STATUSTEXT"]
    assert "Operation timeout" in texts and v.vehicle.missions.busy_link is None
