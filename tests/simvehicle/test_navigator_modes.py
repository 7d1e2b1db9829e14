"""Return, Go to (DO_REPOSITION), Orbit and change speed as PX4 flies them for a multicopter, with a pymavlink
client sending what QGroundControl's buttons and MAVSDK's Action plugin send (in-process vehicle, fake clock)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import Px4Mode, mavlink2
from simvehicle.navigator import ReturnParams, return_altitude

from .inproc import WAKE_S, InProcessVehicle, command, set_param

M = mavlink2


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=1)
    yield ip
    ip.close()


def command_int(v: InProcessVehicle, cmd: int, frame: int, p1: float, p2: float, p3: float, p4: float, x: int, y: int,
                z: float) -> int:
    v.send(v.mav.command_int_encode(1, 1, frame, cmd, 0, 0, p1, p2, p3, p4, x, y, z))
    return v.wait_for("COMMAND_ACK", lambda m: m.command == cmd).result


def local(v: InProcessVehicle) -> np.ndarray:
    return v.vehicle.body.p - v.vehicle.spawn


def take_off(v: InProcessVehicle) -> None:
    assert command(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED
    assert command(v, M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED
    v.run(4.0)
    assert v.vehicle.fsm.mode == Px4Mode.HOLD and local(v)[2] == pytest.approx(2.5, abs=0.15)


def latlon(v: InProcessVehicle, east: float, north: float) -> tuple[int, int]:
    lat, lon, _ = enu_offset_to_geodetic(v.vehicle.spawn + np.array([east, north, 0.0]), v.scenario.home.lat_deg,
                                         v.scenario.home.lon_deg, 0.0)
    return round(lat * 1e7), round(lon * 1e7)


def go_to(v: InProcessVehicle, east: float, north: float, up: float, speed: float = -1.0) -> int:
    """MAVSDK goto_location: COMMAND_INT DO_REPOSITION, GLOBAL_INT, AMSL altitude, change-mode flag."""
    x, y = latlon(v, east, north)
    amsl = v.vehicle.context.identity.home_alt_m + up
    return command_int(v, M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, speed,
                       M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0.0, math.nan, x, y, amsl)


def test_go_to_flies_to_the_point_in_hold_at_the_speed_asked(v: InProcessVehicle) -> None:
    take_off(v)
    assert go_to(v, 8.0, -4.0, 4.0, speed=2.0) == M.MAV_RESULT_ACCEPTED
    v.run(3.0)
    assert np.linalg.norm(v.vehicle.body.v[:2]) == pytest.approx(2.0, abs=0.2)
    v.run(4.5)
    np.testing.assert_allclose(local(v), [8.0, -4.0, 4.0], atol=0.1)
    assert v.vehicle.fsm.mode == Px4Mode.HOLD


def test_change_speed_sets_the_cruise_speed_of_go_to(v: InProcessVehicle) -> None:
    take_off(v)
    assert command(v, M.MAV_CMD_DO_CHANGE_SPEED, 1.0, 1.0, -1.0) == M.MAV_RESULT_ACCEPTED
    go_to(v, 10.0, 0.0, 2.5)
    v.run(2.0)
    assert np.linalg.norm(v.vehicle.body.v[:2]) == pytest.approx(1.0, abs=0.1)
    assert command(v, M.MAV_CMD_DO_CHANGE_SPEED, 1.0, -2.0, -1.0) == M.MAV_RESULT_ACCEPTED  # back to MPC_XY_CRUISE
    assert v.vehicle.fsm.speed_override_mps is None
    assert command(v, M.MAV_CMD_DO_CHANGE_SPEED, 2.0, 1.0, -1.0) == M.MAV_RESULT_DENIED  # climb speed: not here


def test_return_climbs_returns_descends_lands_at_home_and_disarms(v: InProcessVehicle) -> None:
    set_param(v, "RTL_RETURN_ALT", 6.0)
    set_param(v, "RTL_DESCEND_ALT", 3.0)
    take_off(v)
    go_to(v, 12.0, 5.0, 2.5, speed=5.0)
    v.run(6.0)
    assert command(v, M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED
    beat = v.wait_for("HEARTBEAT")
    assert beat.custom_mode == Px4Mode.RTL.custom_mode
    heights, modes, reached_home_high = [], set(), False
    for _ in range(round(30.0 / WAKE_S)):
        v.step()
        v.inbox.clear()
        p = local(v)
        if not v.vehicle.fsm.armed:
            break
        heights.append(p[2])
        modes.add(v.vehicle.fsm.mode)
        if math.hypot(p[0], p[1]) < 0.5 and p[2] > 2.8:
            reached_home_high = True
    assert 5.9 <= max(heights) <= 6.5  # RTL_RETURN_ALT (the cone allows it 13 m out), the climb's stop overshooting
    assert reached_home_high  # returned before descending
    assert not v.vehicle.fsm.armed and v.vehicle.fsm.landed
    assert math.hypot(*local(v)[:2]) < 1.0
    assert v.vehicle.fsm.mode == Px4Mode.HOLD  # disarmed in Return: back to HOLD, ready to arm again
    assert modes == {Px4Mode.RTL}


def test_return_altitude_follows_the_cone_and_never_descends() -> None:
    rp = ReturnParams(return_alt_m=60.0, descend_alt_m=30.0, land_delay_s=0.0, cone_half_angle_deg=45.0)
    home = np.zeros(3)
    assert return_altitude(np.array([40.0, 0.0, 10.0]), home, rp) == pytest.approx(40.0)  # tan 45: height = distance
    assert return_altitude(np.array([10.0, 0.0, 5.0]), home, rp) == pytest.approx(30.0)  # never below DESCEND_ALT
    assert return_altitude(np.array([500.0, 0.0, 5.0]), home, rp) == pytest.approx(60.0)  # RETURN_ALT caps it
    assert return_altitude(np.array([10.0, 0.0, 70.0]), home, rp) == pytest.approx(70.0)  # already higher
    flat = ReturnParams(return_alt_m=60.0, descend_alt_m=30.0, land_delay_s=0.0, cone_half_angle_deg=0.0)
    assert return_altitude(np.array([10.0, 0.0, 5.0]), home, flat) == pytest.approx(60.0)


def test_return_loiters_for_rtl_land_delay_before_landing(v: InProcessVehicle) -> None:
    set_param(v, "RTL_RETURN_ALT", 3.0)
    set_param(v, "RTL_DESCEND_ALT", 3.0)
    set_param(v, "RTL_LAND_DELAY", 2.0)
    take_off(v)
    command(v, M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    v.run(2.0)  # climbing half a metre, then the delay
    assert v.vehicle.fsm.rtl_flight.phase.value == "loiter"
    v.run(1.5)
    assert v.vehicle.fsm.rtl_flight.phase.value == "land"


def test_orbit_circles_the_centre_clockwise_at_the_radius_and_speed(v: InProcessVehicle) -> None:
    take_off(v)
    x, y = latlon(v, 0.0, 0.0)
    amsl = v.vehicle.context.identity.home_alt_m + 2.5
    assert command_int(v, M.MAV_CMD_DO_ORBIT, M.MAV_FRAME_GLOBAL_INT, 4.0, 2.0, 0.0, 0.0, x, y,
                       amsl) == M.MAV_RESULT_ACCEPTED
    assert v.wait_for("HEARTBEAT").custom_mode == Px4Mode.ORBIT.custom_mode
    v.run(8.0)
    angles = []
    for _ in range(40):
        v.run(0.05)
        p = local(v)
        assert math.hypot(p[0], p[1]) == pytest.approx(4.0, abs=0.2)
        assert np.linalg.norm(v.vehicle.body.v[:2]) == pytest.approx(2.0, abs=0.2)
        angles.append(math.atan2(p[1], p[0]))
        to_centre = math.atan2(-p[1], -p[0])
        assert math.remainder(v.vehicle.body.eta[2] - to_centre, 2 * math.pi) == pytest.approx(0.0, abs=0.15)
    turn = np.diff(np.unwrap(angles))
    assert (turn < 0).all()  # clockwise seen from above


def test_orbit_and_return_on_the_ground(v: InProcessVehicle) -> None:
    assert command(v, M.MAV_CMD_DO_ORBIT, 5.0, 1.0, 0.0) == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert command(v, M.MAV_CMD_DO_ORBIT, 0.2, 1.0, 0.0) == M.MAV_RESULT_DENIED  # below the 1 m radius
    assert command(v, M.MAV_CMD_NAV_RETURN_TO_LAUNCH) == M.MAV_RESULT_ACCEPTED  # a mode; nothing flies
    assert command(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_TEMPORARILY_REJECTED  # RTL: no arming
    v.run(1.0)
    assert local(v)[2] == pytest.approx(0.0, abs=0.01)


def test_hold_entered_while_moving_brakes_to_a_stop_without_swinging_back(v: InProcessVehicle) -> None:
    take_off(v)
    x, y = latlon(v, 40.0, 0.0)
    v.send(v.mav.mission_count_encode(1, 1, 1, 0))
    v.wait_for("MISSION_REQUEST_INT")
    v.send(v.mav.mission_item_int_encode(1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT, 1, 1,
                                         0.0, 1.0, 0.0, math.nan, x, y, 2.5, 0))
    assert v.wait_for("MISSION_ACK").type == M.MAV_MISSION_ACCEPTED
    assert command(v, M.MAV_CMD_MISSION_START, 0, 0) == M.MAV_RESULT_ACCEPTED  # at MPC_XY_CRUISE, 5 m/s
    v.run(4.0)
    assert v.vehicle.body.v[0] > 4.5
    base, main, sub = Px4Mode.HOLD.set_mode_params(True)
    assert command(v, M.MAV_CMD_DO_SET_MODE, base, main, sub) == M.MAV_RESULT_ACCEPTED  # QGC's Pause
    east = []
    for _ in range(round(4.0 / WAKE_S)):
        v.step()
        v.inbox.clear()
        east.append(local(v)[0])
    stop = 25.0 / (2 * 3.0)  # v^2 / (2 MPC_ACC_HOR)
    assert np.all(np.diff(east) > -0.01)  # it never comes back
    assert east[-1] - east[0] == pytest.approx(stop, abs=0.8) and abs(v.vehicle.body.v[0]) < 0.1


def test_orbit_speed_is_capped_by_the_centripetal_limit_and_reposition_needs_its_mode_bit(v: InProcessVehicle) -> None:
    take_off(v)
    x, y = latlon(v, 0.0, 0.0)
    assert command_int(v, M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_INT, -1.0, 0.0, 0.0, math.nan, x, y,
                       v.vehicle.context.identity.home_alt_m + 3.0) == M.MAV_RESULT_UNSUPPORTED  # PX4's Commander
    assert command(v, M.MAV_CMD_DO_ORBIT, 1.0, 12.0, 0.0) == M.MAV_RESULT_ACCEPTED  # radius 1 m at 12 m/s
    assert v.vehicle.fsm.orbit.speed_mps == pytest.approx(math.sqrt(3.0 * 1.0))  # sqrt(MPC_ACC_HOR r)
