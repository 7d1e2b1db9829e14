"""The offboard probes: start() refused without a setpoint, then each kind of setpoint PX4 honours (position,
velocity, acceleration, global position, attitude, body rates) flown from a hover, the actuator-control stream PX4
no longer takes, is_active() and stop()."""
from __future__ import annotations

import math
import time
from typing import Callable

from mavsdk.plugins.offboard import (AccelerationNed, ActuatorControl, ActuatorControlGroup, Attitude, AttitudeRate,
                                     OffboardResult, PositionGlobalYaw, PositionNedYaw, VelocityBodyYawspeed,
                                     VelocityNedYaw)

from .core import Ctx, angle_diff_deg, dist_m, err, expect_refusal, offset, probe


@probe("offboard.start_without_setpoint")
def _(c: Ctx):
    """offboard.start() before any setpoint: NO_SETPOINT_SET (MAVSDK refuses before asking PX4); not active."""
    e = expect_refusal(c.offboard.start, ok=(OffboardResult.NO_SETPOINT_SET,))
    c.check(not c.offboard.is_active(), "is_active() True")
    return err(e)


def _offboard_flight(c: Ctx, send: Callable[[], None], check: Callable[[], str], settle: float = 0.5) -> str:
    """Hover, stream the setpoint, start offboard, check what it does, stop (back to HOLD)."""
    c.takeoff()
    c.touch_offboard()
    send()
    c.sleep(settle)
    c.shared["offboard_t0"] = time.monotonic()
    c.offboard.start()
    c.wait(lambda: c.mode() == "OFFBOARD", 2, "flight mode OFFBOARD")
    detail = check()
    c.offboard.stop()
    c.wait(lambda: c.mode() == "HOLD", 3, "HOLD after offboard.stop()")
    return detail


def _reach_ned(c: Ctx, n: float, e: float, d: float, timeout: float = 10.0) -> str:
    t0 = c.shared.get("offboard_t0", time.monotonic())

    def there():
        p = c.ned().position
        return math.sqrt((p.north_m - n) ** 2 + (p.east_m - e) ** 2 + (p.down_m - d) ** 2) < 0.5
    c.wait(there, timeout, "arrival within 0.5 m of the setpoint")
    return f"reached the setpoint 2 m north {time.monotonic() - t0:.1f} s after start()"


@probe("offboard.set_position_ned", timeout=30)
def _(c: Ctx):
    """offboard.set_position_ned(2 m north, same height) + start(): PX4 honours SET_POSITION_TARGET_LOCAL_NED:
    flight mode OFFBOARD, flies to the point; stop() -> HOLD."""
    box = {}

    def send():
        p = c.ned().position
        box["t"] = (p.north_m + 2.0, p.east_m, p.down_m)
        c.offboard.set_position_ned(PositionNedYaw(*box["t"], c.yaw()))
    return _offboard_flight(c, send, lambda: _reach_ned(c, *box["t"]))


@probe("offboard.set_velocity_ned", timeout=30)
def _(c: Ctx):
    """offboard.set_velocity_ned(1 m/s north) + start(): PX4 honours velocity setpoints: OFFBOARD, ~1 m/s north at
    constant height; stop() -> HOLD."""
    def check():
        c.sleep(3.0)
        v = c.tel.velocity_ned()
        c.check(abs(v.north_m_s - 1.0) < 0.3 and abs(v.east_m_s) < 0.3 and abs(v.down_m_s) < 0.3, f"{v}")
        return f"v north {v.north_m_s:.2f} m/s"
    return _offboard_flight(c, lambda: c.offboard.set_velocity_ned(VelocityNedYaw(1.0, 0.0, 0.0, c.yaw())), check)


@probe("offboard.set_velocity_body", timeout=30)
def _(c: Ctx):
    """offboard.set_velocity_body(1 m/s forward) + start(): PX4 honours body-frame velocity (MAV_FRAME_BODY_NED):
    ~1 m/s along the heading; stop() -> HOLD."""
    def check():
        c.sleep(3.0)
        v, h = c.tel.velocity_ned(), math.radians(c.yaw())
        along = v.north_m_s * math.cos(h) + v.east_m_s * math.sin(h)
        c.check(abs(along - 1.0) < 0.3 and abs(v.down_m_s) < 0.3, f"{v} (along heading {along:.2f})")
        return f"{along:.2f} m/s along the heading"
    return _offboard_flight(c, lambda: c.offboard.set_velocity_body(VelocityBodyYawspeed(1.0, 0.0, 0.0, 0.0)), check)


@probe("offboard.set_position_velocity_ned", timeout=30)
def _(c: Ctx):
    """offboard.set_position_velocity_ned(2 m north, zero feed-forward) + start(): PX4 honours it: flies to the point;
    stop() -> HOLD."""
    box = {}

    def send():
        p, yaw = c.ned().position, c.yaw()
        box["t"] = (p.north_m + 2.0, p.east_m, p.down_m)
        c.offboard.set_position_velocity_ned(PositionNedYaw(*box["t"], yaw), VelocityNedYaw(0.0, 0.0, 0.0, yaw))
    return _offboard_flight(c, send, lambda: _reach_ned(c, *box["t"]))


@probe("offboard.set_acceleration_ned", timeout=30)
def _(c: Ctx):
    """offboard.set_acceleration_ned(0.5 m/s^2 north) + start(): PX4 honours acceleration setpoints (hover thrust
    added): accelerates north at constant height; stop() -> HOLD."""
    def check():
        a0 = c.rel_alt()
        c.sleep(2.0)
        v = c.tel.velocity_ned()
        c.check(v.north_m_s > 0.4 and abs(c.rel_alt() - a0) < 0.5, f"{v}, alt {a0:.2f} -> {c.rel_alt():.2f}")
        return f"v north {v.north_m_s:.2f} m/s after 2 s"
    return _offboard_flight(c, lambda: c.offboard.set_acceleration_ned(AccelerationNed(0.5, 0.0, 0.0)), check)


@probe("offboard.set_position_global", timeout=30)
def _(c: Ctx):
    """offboard.set_position_global(2 m north, same relative altitude) + start(): PX4 honours
    SET_POSITION_TARGET_GLOBAL_INT: flies there; stop() -> HOLD."""
    box = {}

    def send():
        p = c.tel.position()
        box["t"] = offset(p.latitude_deg, p.longitude_deg, 2.0, 0.0)
        c.offboard.set_position_global(PositionGlobalYaw(box["t"][0], box["t"][1], p.relative_altitude_m, c.yaw(),
                                                         PositionGlobalYaw.AltitudeType.REL_HOME))

    def check():
        t0 = c.shared.get("offboard_t0", time.monotonic())
        c.wait(lambda: dist_m(*box["t"], c.tel.position().latitude_deg, c.tel.position().longitude_deg) < 0.6, 10,
               "arrival within 0.6 m")
        return f"reached it {time.monotonic() - t0:.1f} s after start()"
    return _offboard_flight(c, send, check)


@probe("offboard.set_attitude", timeout=30)
def _(c: Ctx):
    """offboard.set_attitude(roll 5 deg, hover thrust) + start(): PX4 honours SET_ATTITUDE_TARGET: OFFBOARD, rolls
    to 5 deg; stop() -> HOLD."""
    hover = c.param.get_param_float("MPC_THR_HOVER")

    def check():
        c.sleep(1.5)
        r = c.tel.attitude_euler().roll_deg
        c.check(abs(r - 5.0) < 2.0, f"roll {r:.1f} deg")
        return f"roll {r:.1f} deg at thrust {hover:g}"
    return _offboard_flight(c, lambda: c.offboard.set_attitude(Attitude(5.0, 0.0, c.yaw(), hover)), check)


@probe("offboard.set_attitude_rate", timeout=30)
def _(c: Ctx):
    """offboard.set_attitude_rate(yaw 20 deg/s, hover thrust) + start(): PX4 honours body-rate setpoints: OFFBOARD,
    yaws at ~20 deg/s; stop() -> HOLD."""
    hover = c.param.get_param_float("MPC_THR_HOVER")

    def check():
        y0 = c.yaw()
        c.sleep(2.0)
        turned = angle_diff_deg(c.yaw(), y0)
        c.check(turned > 20, f"yawed {turned:.1f} deg in 2 s")
        return f"yawed {turned:.1f} deg in 2 s"
    return _offboard_flight(c, lambda: c.offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 20.0, hover)), check)


@probe("offboard.set_actuator_control", timeout=25)
def _(c: Ctx):
    """offboard.set_actuator_control(): PX4 >= 1.14 no longer takes SET_ACTUATOR_CONTROL_TARGET (control allocation
    replaced the mixer groups): the stream is no offboard signal, start() is refused, the vehicle keeps hovering in
    HOLD."""
    c.takeoff()
    c.touch_offboard()
    c.offboard.set_actuator_control(ActuatorControl([ActuatorControlGroup([0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0])]))
    c.sleep(0.5)
    e = expect_refusal(c.offboard.start)
    c.sleep(0.5)
    c.check(c.mode() == "HOLD" and c.tel.in_air(), f"after the refusal: {c.state()}")
    return f"{err(e)}, still hovering in HOLD"


@probe("offboard.is_active", timeout=30)
def _(c: Ctx):
    """offboard.is_active(): False before start(), True in OFFBOARD (attitude setpoints, which PX4 honours), False
    after stop()."""
    hover = c.param.get_param_float("MPC_THR_HOVER")
    states = [c.offboard.is_active()]

    def check():
        states.append(c.offboard.is_active())
        return ""
    _offboard_flight(c, lambda: c.offboard.set_attitude(Attitude(0.0, 0.0, c.yaw(), hover)), check)
    states.append(c.offboard.is_active())
    c.check(states == [False, True, False], f"is_active before/during/after: {states}")
    return "False, True, False"


@probe("offboard.stop", timeout=30)
def _(c: Ctx):
    """offboard.stop() in OFFBOARD: accepted, flight mode HOLD, the vehicle holds where it is (< 1 m drift in 2 s)."""
    hover = c.param.get_param_float("MPC_THR_HOVER")
    _offboard_flight(c, lambda: c.offboard.set_attitude(Attitude(0.0, 0.0, c.yaw(), hover)), lambda: "")
    c.sleep(1.0)
    p0 = c.tel.position()
    c.sleep(2.0)
    p1 = c.tel.position()
    drift = math.hypot(dist_m(p0.latitude_deg, p0.longitude_deg, p1.latitude_deg, p1.longitude_deg),
                       p1.relative_altitude_m - p0.relative_altitude_m)
    c.check(c.mode() == "HOLD" and c.tel.in_air() and drift < 1.0, f"drift {drift:.2f} m ({c.state()})")
    return f"HOLD, drift {drift:.2f} m in 2 s"
