"""The PX4 mode / arming / failsafe rules, driven with explicit times (no sockets, no clock)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, Px4Mode, mavlink2
from simvehicle.setpoints import SetpointRejected, parse_attitude_target
from simvehicle.state import Behaviour, FlightState
from simvehicle.streams import StreamScheduler

ACC, TMP, DEN = mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED, mavlink2.MAV_RESULT_DENIED
LEVEL = (1.0, 0.0, 0.0, 0.0)
GROUND = np.zeros(3)


def _fsm(**kw) -> FlightState:
    f = FlightState(Behaviour(**kw), boot_s=0.0)
    f.update(0.0, True, GROUND, 0.0)
    return f


def _sp(f: FlightState, t: float, thrust: float = 0.0) -> None:
    f.on_setpoint(parse_attitude_target(ATTITUDE_THRUST_TYPE_MASK, LEVEL, thrust, t))


def _fly(f: FlightState, t0: float, t1: float, dt: float = 0.01, z: float = 2.0, stream: bool = True) -> None:
    """Airborne between t0 and t1 (setpoints streamed if `stream`)."""
    for t in np.arange(t0, t1, dt):
        if stream:
            _sp(f, t, 0.5)
        f.update(t, False, np.array([0.0, 0.0, z]), 0.0)


def test_boot_state() -> None:
    f = _fsm()
    assert (f.armed, f.mode, f.landed) == (False, Px4Mode.HOLD, True)
    assert f.system_status == mavlink2.MAV_STATE_STANDBY and f.base_mode == 29
    assert f.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND


def test_offboard_when_armed_requires_a_fresh_stream() -> None:
    f = _fsm()
    assert f.request_arm(0.1, True) == ACC
    assert f.request_mode(0.2, Px4Mode.OFFBOARD) == TMP
    _sp(f, 0.3)
    assert f.request_mode(0.4, Px4Mode.OFFBOARD) == ACC and f.base_mode == 145
    assert f.custom_mode == 393216


def test_offboard_when_disarmed_is_always_accepted_but_arming_then_needs_setpoints() -> None:
    f = _fsm()
    assert f.request_mode(0.1, Px4Mode.OFFBOARD) == ACC
    assert f.request_arm(0.2, True) == TMP  # §3.5.4
    _sp(f, 0.3)
    assert f.request_arm(0.4, True) == ACC


def test_unsupported_mode_and_disarm_in_air() -> None:
    f = _fsm()
    assert f.request_mode(0.1, Px4Mode.POSCTL) == DEN and f.request_mode(0.1, None) == DEN
    _sp(f, 0.1)
    f.request_arm(0.2, True)
    f.request_mode(0.3, Px4Mode.OFFBOARD)
    _fly(f, 0.3, 1.0)
    assert f.request_arm(1.0, False) == TMP
    assert f.request_arm(1.0, False, force=True) == ACC and not f.armed


@pytest.mark.parametrize("action", [Px4Mode.HOLD, Px4Mode.LAND])
def test_offboard_loss_after_timeout(action: Px4Mode) -> None:
    f = _fsm(offboard_loss_action=action)
    _sp(f, 0.0)
    f.request_arm(0.1, True)
    f.request_mode(0.1, Px4Mode.OFFBOARD)
    _fly(f, 0.1, 2.0)  # last setpoint at 1.99
    _fly(f, 2.0, 2.98, stream=False)
    assert f.mode == Px4Mode.OFFBOARD and not f.failsafe
    _fly(f, 2.98, 3.01, stream=False)
    assert f.mode == action and f.failsafe and f.system_status == mavlink2.MAV_STATE_CRITICAL
    assert any("Offboard loss" in text for _, text in f.outbox)
    np.testing.assert_allclose(f.mode_target_m, [0.0, 0.0, 2.0])  # HOLD / LAND from where it was


def test_land_disarms_on_touchdown_after_landed_detection() -> None:
    f = _fsm()
    _sp(f, 0.0)
    f.request_arm(0.1, True)
    f.request_mode(0.1, Px4Mode.OFFBOARD)
    _fly(f, 0.1, 1.0)
    assert f.request_mode(1.0, Px4Mode.LAND) == ACC
    assert f.landed_state == mavlink2.MAV_LANDED_STATE_LANDING
    f.update(1.5, True, GROUND, 0.0)
    assert f.armed and not f.landed  # contact, but not yet "landed"
    f.update(1.5 + f.behaviour.land_detect_s, True, GROUND, 0.0)
    assert f.landed and not f.armed


def test_after_an_automatic_landing_it_arms_again_in_hold_and_waits_com_disarm_prflt() -> None:
    """As PX4: Land mode prevents arming, and a disarm there leaves the vehicle in Hold, so arming right after the
    landing works; armed on the ground it then disarms after COM_DISARM_PRFLT, not at once."""
    f = _fsm(disarm_preflight_s=10.0)
    _sp(f, 0.0)
    f.request_arm(0.1, True)
    f.request_mode(0.1, Px4Mode.OFFBOARD)
    _fly(f, 0.1, 1.0)
    f.request_mode(1.0, Px4Mode.LAND)
    f.update(1.5, True, GROUND, 0.0)
    f.update(1.5 + f.behaviour.land_detect_s, True, GROUND, 0.0)
    assert not f.armed and f.mode == Px4Mode.HOLD
    t = 2.0
    assert f.request_arm(t, True) == ACC and f.ground_idle
    f.update(t + 9.9, True, GROUND, 0.0)
    assert f.armed and f.mode == Px4Mode.HOLD
    f.update(t + 10.0, True, GROUND, 0.0)
    assert not f.armed
    f.request_mode(20.0, Px4Mode.LAND)  # disarmed, a ground station may select Land; it does not arm there
    assert f.request_arm(20.0, True) == TMP and not f.armed


def test_auto_disarm_preflight_and_after_landing() -> None:
    f = _fsm(disarm_preflight_s=10.0)
    f.request_arm(0.0, True)
    assert f.ground_idle  # armed in HOLD on the ground: motors idle, no takeoff
    f.update(9.9, True, GROUND, 0.0)
    assert f.armed
    f.update(10.0, True, GROUND, 0.0)
    assert not f.armed

    f = _fsm(disarm_after_land_s=2.0)
    _sp(f, 0.0)
    f.request_arm(0.0, True)
    f.request_mode(0.0, Px4Mode.OFFBOARD)
    _fly(f, 0.0, 1.0)
    for t in np.arange(1.0, 3.2, 0.01):  # back on the ground in OFFBOARD, stream continues
        _sp(f, t)
        f.update(t, True, GROUND, 0.0)
    assert f.armed
    for t in np.arange(3.2, 3.5, 0.01):
        _sp(f, t)
        f.update(t, True, GROUND, 0.0)
    assert not f.armed  # landed at 1.3 (0.3 s detection) + 2.0 s


def test_takeoff_climbs_then_holds() -> None:
    f = _fsm(takeoff_alt_m=2.5)
    assert f.request_mode(0.0, Px4Mode.TAKEOFF) == ACC
    f.request_arm(0.1, True)
    np.testing.assert_allclose(f.mode_target_m, [0.0, 0.0, 2.5])
    f.update(0.5, False, np.array([0.0, 0.0, 1.0]), 0.0)
    assert f.mode == Px4Mode.TAKEOFF and f.landed_state == mavlink2.MAV_LANDED_STATE_TAKEOFF
    f.update(1.5, False, np.array([0.0, 0.0, 2.45]), 0.0)
    assert f.mode == Px4Mode.HOLD and not f.ground_idle


def test_gcs_loss_is_reported_once() -> None:
    f = _fsm(gcs_loss_timeout_s=10.0)
    f.on_gcs_heartbeat(0.0)
    f.update(9.0, True, GROUND, 0.0)
    assert not f.gcs_lost
    f.update(10.5, True, GROUND, 0.0)
    f.update(11.0, True, GROUND, 0.0)
    assert f.gcs_lost and sum("GCS connection lost" in t for _, t in f.outbox) == 1


@pytest.mark.parametrize(
    "mask, q, thrust",
    [
        (ATTITUDE_THRUST_TYPE_MASK, (math.nan, 0, 0, 0), 0.5),
        (ATTITUDE_THRUST_TYPE_MASK, (0.9, 0, 0, 0), 0.5),
        (ATTITUDE_THRUST_TYPE_MASK, (1, 0, 0, math.inf), 0.5),
        (ATTITUDE_THRUST_TYPE_MASK, LEVEL, 1.01),
        (ATTITUDE_THRUST_TYPE_MASK, LEVEL, -0.01),
        (ATTITUDE_THRUST_TYPE_MASK, LEVEL, math.nan),
        (mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE, LEVEL, 0.5),
        (ATTITUDE_THRUST_TYPE_MASK | mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, LEVEL, 0.5),
    ],
)
def test_bad_setpoints_are_rejected(mask, q, thrust) -> None:
    with pytest.raises(SetpointRejected):
        parse_attitude_target(mask, q, thrust, 0.0)


def test_setpoint_quaternion_maps_to_enu_euler() -> None:
    # NED identity = level, facing North = ENU yaw +90 deg; a 1e-4 norm error is accepted and normalised.
    sp = parse_attitude_target(ATTITUDE_THRUST_TYPE_MASK, (1.0001, 0, 0, 0), 0.5, 1.0)
    np.testing.assert_allclose(sp.eta_enu_rad, [0.0, 0.0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(sp.q_ned_frd), 1.0)


def test_stream_scheduler_rates_and_intervals() -> None:
    sched = StreamScheduler(0.0, {mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 50.0, mavlink2.MAVLINK_MSG_ID_HEARTBEAT: 1.0})
    lpn = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    counts: dict[int, int] = {}
    for k in range(1000):  # 2 s at a 2 ms wake
        for m in sched.due(k * 0.002):
            counts[m] = counts.get(m, 0) + 1
    assert counts[lpn] == pytest.approx(100, abs=1) and counts[mavlink2.MAVLINK_MSG_ID_HEARTBEAT] == 2
    assert sched.set_interval(2.0, lpn, 10_000) and sched.interval_us(lpn) == 10_000
    assert sched.set_interval(2.0, lpn, -1) and sched.interval_us(lpn) == -1
    assert sched.set_interval(2.0, lpn, 0) and sched.interval_us(lpn) == 20_000
    assert not sched.set_interval(2.0, 9999, 1000)
