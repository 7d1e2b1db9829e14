"""Offboard setpoints besides attitude, as PX4 takes them (SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT, the
body-rate fields of SET_ATTITUDE_TARGET), flown by the in-process vehicle on a fake clock with a pymavlink client
that streams them at 50 Hz, arms and switches to OFFBOARD as MAVSDK's Offboard plugin does."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.px4 import Px4Mode, mavlink2

from .inproc import WAKE_S, InProcessVehicle, command

M = mavlink2
IGNORE_ALL_BUT_POSITION = 0b0000_1101_1111_1000  # MAVSDK set_position_ned: velocity, acceleration, yaw rate ignored
IGNORE_ALL_BUT_VELOCITY = 0b0000_1101_1100_0111  # MAVSDK set_velocity_ned: position, acceleration, yaw rate ignored
IGNORE_POSITION_VELOCITY = (M.POSITION_TARGET_TYPEMASK_X_IGNORE | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
                            | M.POSITION_TARGET_TYPEMASK_Z_IGNORE | M.POSITION_TARGET_TYPEMASK_VX_IGNORE
                            | M.POSITION_TARGET_TYPEMASK_VY_IGNORE | M.POSITION_TARGET_TYPEMASK_VZ_IGNORE)
STREAM_EVERY = 4  # wakes of 5 ms: 50 Hz


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=1)
    yield ip
    ip.close()


def local_ned(v: InProcessVehicle, type_mask: int, frame: int = M.MAV_FRAME_LOCAL_NED, pos=(0.0, 0.0, 0.0),
              vel=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0), yaw: float = 0.0, yaw_rate: float = 0.0):
    return v.mav.set_position_target_local_ned_encode(0, 1, 1, frame, type_mask, *pos, *vel, *acc, yaw, yaw_rate)


def fly(v: InProcessVehicle, make, seconds: float, probe=None) -> list:
    """Stream `make()` at 50 Hz for `seconds` of fake time; `probe(v)` sampled every wake."""
    samples = []
    for k in range(round(seconds / WAKE_S)):
        if k % STREAM_EVERY == 0:
            v.send(make())
        v.step()
        v.inbox.clear()
        if probe is not None:
            samples.append(probe(v))
    return samples


def start_offboard(v: InProcessVehicle, make) -> None:
    """MAVSDK's order: setpoints first, then OFFBOARD, then arm (PX4 refuses OFFBOARD without a stream)."""
    fly(v, make, 0.3)
    base, main, sub = Px4Mode.OFFBOARD.set_mode_params(False)
    v.send(make())
    assert command(v, M.MAV_CMD_DO_SET_MODE, base, main, sub) == M.MAV_RESULT_ACCEPTED
    v.send(make())
    assert command(v, M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == M.MAV_RESULT_ACCEPTED


def position(v: InProcessVehicle) -> np.ndarray:
    return v.vehicle.body.p - v.vehicle.spawn


def test_a_position_step_of_5_m_settles_inside_4_s_with_little_overshoot(v: InProcessVehicle) -> None:
    # climb to 3 m first (NED z = -3), then a 5 m step North: ENU +y
    start_offboard(v, lambda: local_ned(v, IGNORE_ALL_BUT_POSITION, pos=(0.0, 0.0, -3.0), yaw=0.0))
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_POSITION, pos=(0.0, 0.0, -3.0)), 6.0)
    np.testing.assert_allclose(position(v), [0.0, 0.0, 3.0], atol=0.05)
    north = fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_POSITION, pos=(5.0, 0.0, -3.0)), 8.0,
                probe=lambda v: position(v)[1])
    t = np.arange(1, len(north) + 1) * WAKE_S
    outside = np.abs(np.asarray(north) - 5.0) > 0.2
    settle = t[np.nonzero(outside)[0][-1] + 1]
    assert settle <= 4.0, f"within 0.2 m of the step only after {settle:.2f} s"
    assert max(north) <= 5.5, f"overshoot {100 * (max(north) - 5) / 5:.1f} %"
    assert v.vehicle.fsm.mode == Px4Mode.OFFBOARD and v.vehicle.fsm.armed


def test_a_velocity_setpoint_is_tracked_in_ned_and_limited(v: InProcessVehicle) -> None:
    start_offboard(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)))
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)), 5.0)
    assert v.vehicle.body.v[2] == pytest.approx(1.0, abs=0.1)  # NED down -1 = ENU up +1
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 2.0, 0.0)), 6.0)
    np.testing.assert_allclose(v.vehicle.body.v, [2.0, 0.0, 0.0], atol=0.1)  # East
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, 9.0)), 2.5)
    assert v.vehicle.body.v[2] == pytest.approx(-1.5, abs=0.1)  # MPC_Z_VEL_MAX_DN


def test_body_ned_velocity_turns_with_the_vehicle_and_yaw_rate_turns_it(v: InProcessVehicle) -> None:
    start_offboard(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)))
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)), 2.5)
    yaw0 = v.vehicle.body.eta[2]  # the boot heading: East (ENU yaw 0)
    forward = IGNORE_POSITION_VELOCITY & ~M.POSITION_TARGET_TYPEMASK_VX_IGNORE & ~M.POSITION_TARGET_TYPEMASK_VY_IGNORE
    forward = (forward & ~M.POSITION_TARGET_TYPEMASK_VZ_IGNORE) | 0b0000_0111_0000_0000
    fly(v, lambda: local_ned(v, forward | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE, frame=M.MAV_FRAME_BODY_NED,
                             vel=(1.5, 0.0, 0.0)), 4.0)
    heading = np.array([math.cos(yaw0), math.sin(yaw0)])
    assert float(v.vehicle.body.v[:2] @ heading) == pytest.approx(1.5, abs=0.15)
    yaw_rate = forward | M.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    yaw_rate &= ~M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    fly(v, lambda: local_ned(v, yaw_rate, frame=M.MAV_FRAME_BODY_NED, yaw_rate=math.radians(30)), 3.0)
    turned = math.remainder(v.vehicle.body.eta[2] - yaw0, 2 * math.pi)
    assert turned == pytest.approx(-math.radians(90), abs=math.radians(10))  # NED +30 deg/s = clockwise = ENU -


def test_an_acceleration_setpoint_alone_accelerates(v: InProcessVehicle) -> None:
    climb = IGNORE_ALL_BUT_VELOCITY
    start_offboard(v, lambda: local_ned(v, climb, vel=(0.0, 0.0, -1.0)))
    fly(v, lambda: local_ned(v, climb, vel=(0.0, 0.0, -1.0)), 2.5)
    accel_east = IGNORE_POSITION_VELOCITY | M.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
    v0 = v.vehicle.body.v.copy()
    fly(v, lambda: local_ned(v, accel_east, acc=(0.0, 1.0, 0.0)), 1.0)
    assert v.vehicle.body.v[0] - v0[0] == pytest.approx(1.0, abs=0.25)  # 1 m/s^2 East for 1 s


def test_a_global_position_setpoint_flies_to_the_point(v: InProcessVehicle) -> None:
    ident = v.vehicle.context.identity
    spawn = v.vehicle.spawn
    lat, lon, _ = enu_offset_to_geodetic(spawn + np.array([3.0, -2.0, 0.0]), v.scenario.home.lat_deg,
                                         v.scenario.home.lon_deg, 0.0)
    mask = 0b0000_1101_1111_1000

    def make():
        return v.mav.set_position_target_global_int_encode(0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask,
                                                          round(lat * 1e7), round(lon * 1e7), 4.0,
                                                          0, 0, 0, 0, 0, 0, 0.0, 0.0)
    start_offboard(v, make)
    fly(v, make, 10.0)
    np.testing.assert_allclose(position(v), [3.0, -2.0, 4.0 + ident.home_alt_m - v.scenario.home.alt_m - spawn[2]],
                               atol=0.1)


def test_body_rates_move_the_attitude_and_thrust_holds(v: InProcessVehicle) -> None:
    rates = M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
    hover = v.vehicle.model.hover_thrust

    def make(roll_rate: float = 0.0, thrust: float = 0.62):
        return v.mav.set_attitude_target_encode(0, 1, 1, rates, [1.0, 0, 0, 0], roll_rate, 0.0, 0.0, thrust)
    start_offboard(v, make)
    fly(v, make, 1.5)
    assert v.vehicle.body.p[2] > v.vehicle.spawn[2] + 0.3  # thrust above hover: it climbs, level
    assert abs(v.vehicle.body.eta[0]) < 0.02
    fly(v, lambda: make(math.radians(20), hover + 0.05), 0.5)
    assert v.vehicle.body.eta[0] == pytest.approx(math.radians(10), abs=math.radians(3))  # roll: FRD = FLU


def test_trajectory_setpoints_keep_the_offboard_loss_rule(v: InProcessVehicle) -> None:
    start_offboard(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)))
    fly(v, lambda: local_ned(v, IGNORE_ALL_BUT_VELOCITY, vel=(0.0, 0.0, -1.0)), 2.0)
    v.run(v.vehicle.fsm.behaviour.offboard_loss_timeout_s + 0.1)  # the stream stops
    assert v.vehicle.fsm.mode == Px4Mode.HOLD and v.vehicle.fsm.failsafe


@pytest.mark.parametrize("frame, mask, why", [
    (M.MAV_FRAME_LOCAL_OFFSET_NED, IGNORE_ALL_BUT_POSITION, "coordinate frame 7 unsupported"),
    (M.MAV_FRAME_LOCAL_NED, IGNORE_POSITION_VELOCITY | M.POSITION_TARGET_TYPEMASK_FORCE_SET, "force not supported"),
    (M.MAV_FRAME_LOCAL_NED, 0b0000_1111_1111_1111, "invalid"),
])
def test_what_px4_refuses_is_refused_and_counted(v: InProcessVehicle, frame: int, mask: int, why: str) -> None:
    v.send(local_ned(v, mask, frame=frame, pos=(1.0, 2.0, -3.0)))
    v.run(0.02)
    server = v.vehicle.server
    assert server.rejected["bad_setpoint"] == 1 and why in server._last_reject_reason
    assert v.vehicle.fsm.setpoint is None


def test_a_setpoint_with_an_infinite_field_is_refused(v: InProcessVehicle) -> None:
    v.send(local_ned(v, IGNORE_ALL_BUT_POSITION, pos=(math.inf, 0.0, -3.0)))
    v.run(0.02)
    assert v.vehicle.server.rejected["bad_setpoint"] == 1 and v.vehicle.fsm.setpoint is None


def test_a_setpoint_leaving_an_axis_free_is_refused_as_px4_refuses_it(v: InProcessVehicle) -> None:
    only_xy = IGNORE_ALL_BUT_POSITION | M.POSITION_TARGET_TYPEMASK_Z_IGNORE  # z neither held nor moved
    v.send(local_ned(v, only_xy, pos=(1.0, 2.0, 0.0)))
    v.run(0.02)
    assert v.vehicle.server.rejected["bad_setpoint"] == 1 and "every axis" in v.vehicle.server._last_reject_reason
