"""The action probes: on the ground (arm, disarm, kill, the refused reboot, the takeoff/RTL altitudes and speeds),
then in flight (takeoff, land, hold, the refused disarm, return to launch, go to, orbit). Each starts landed and
disarmed; the runner lands and disarms after it."""
from __future__ import annotations

import time

from mavsdk import MavsdkError
from mavsdk.plugins.action import ActionResult, OrbitYawBehavior

from .core import Ctx, Fail, dist_m, err, expect_refusal, name_of, offset, probe


# --- on the ground --------------------------------------------------------------------------------------------
@probe("action.arm")
def _(c: Ctx):
    """action.arm() landed, disarmed, in HOLD: accepted, armed within 1 s (motors idle)."""
    c.ensure_ground()
    t0 = time.monotonic()
    c.action.arm()
    c.wait(c.tel.armed, 1.5, "armed state")
    return f"armed in {time.monotonic() - t0:.2f} s, mode {c.mode()}"


@probe("action.disarm")
def _(c: Ctx):
    """action.disarm() armed on the ground: accepted, disarmed."""
    c.arm()
    c.action.disarm()
    c.wait(lambda: not c.tel.armed(), 2, "disarmed state")
    return "disarmed"


@probe("action.kill")
def _(c: Ctx):
    """action.kill() (ARM_DISARM 0 with 21196) armed on the ground: accepted, disarmed at once. (In the air PX4 stops
    the motors and the vehicle falls: not probed.)"""
    c.arm()
    c.action.kill()
    c.wait(lambda: not c.tel.armed(), 1.5, "disarmed state")
    return "disarmed"


@probe("action.reboot_while_armed")
def _(c: Ctx):
    """action.reboot() while armed: PX4 Commander denies PREFLIGHT_REBOOT_SHUTDOWN when armed (COMMAND_DENIED) and
    stays armed. (Disarmed, PX4 would reboot: not probed.)"""
    c.arm()
    e = expect_refusal(c.action.reboot, ok=(ActionResult.COMMAND_DENIED,))
    c.check(c.tel.armed(), "disarmed after the refused reboot")
    return err(e)


@probe("action.set_takeoff_altitude")
def _(c: Ctx):
    """action.get_takeoff_altitude() / set_takeoff_altitude(3.0): MIS_TAKEOFF_ALT, PX4's default 2.5 m; set to 3.0,
    read back 3.0 (restored)."""
    v0 = c.action.get_takeoff_altitude()
    c.check(abs(v0 - 2.5) < 1e-3, f"get_takeoff_altitude() {v0}, not PX4's default 2.5")
    try:
        c.action.set_takeoff_altitude(3.0)
        v = c.action.get_takeoff_altitude()
        p = c.param.get_param_float("MIS_TAKEOFF_ALT")
        c.check(abs(v - 3.0) < 1e-3 and abs(p - 3.0) < 1e-3, f"get {v}, MIS_TAKEOFF_ALT {p}")
    finally:
        c.action.set_takeoff_altitude(2.5)
    return "3.0 m (MIS_TAKEOFF_ALT)"


@probe("action.set_return_to_launch_altitude")
def _(c: Ctx):
    """action.get_return_to_launch_altitude() / set_return_to_launch_altitude(5): RTL_RETURN_ALT, PX4's default 60 m;
    set to 5, read back 5 (restored)."""
    old = c.action.get_return_to_launch_altitude()
    c.check(abs(old - 60.0) < 1e-3, f"get_return_to_launch_altitude() {old}, not PX4's default 60")
    try:
        c.action.set_return_to_launch_altitude(5.0)
        v = c.action.get_return_to_launch_altitude()
        c.check(abs(v - 5.0) < 1e-3, f"read back {v}")
    finally:
        c.action.set_return_to_launch_altitude(old)
    return f"5 m (restored {old:g})"


@probe("action.set_maximum_speed")
def _(c: Ctx):
    """set_maximum_speed/get_maximum_speed were removed from MAVSDK (none in 4.1); what they set, MPC_XY_VEL_MAX, by
    param: set 10 m/s, read back 10 (PX4 default 12; restored)."""
    c.check(not hasattr(c.action, "set_maximum_speed"), "MAVSDK has set_maximum_speed again: probe it directly")
    old = c.param.get_param_float("MPC_XY_VEL_MAX")
    try:
        c.param.set_param_float("MPC_XY_VEL_MAX", 10.0)
        v = c.param.get_param_float("MPC_XY_VEL_MAX")
        c.check(abs(v - 10.0) < 1e-6, f"read back {v}")
    finally:
        c.param.set_param_float("MPC_XY_VEL_MAX", old)
    return f"MPC_XY_VEL_MAX 10 (was {old:g})"


@probe("action.set_current_speed")
def _(c: Ctx):
    """action.set_current_speed(3): MAV_CMD_DO_CHANGE_SPEED, which PX4's navigator acknowledges ACCEPTED in any
    state."""
    c.action.set_current_speed(3.0)
    return "accepted"


# --- in flight (each probe starts landed and disarmed; the runner lands and disarms after it) -----------------
@probe("action.takeoff", timeout=20)
def _(c: Ctx):
    """action.takeoff() armed on the ground: accepted, flight mode TAKEOFF (landed state TAKING_OFF), climbs to
    MIS_TAKEOFF_ALT (2.5 m) and switches to HOLD there."""
    target = c.action.get_takeoff_altitude()
    c.arm()
    c.action.takeoff()
    seen = set()

    def up():
        seen.add((c.mode(), name_of(c.tel.landed_state())))
        return c.mode() == "HOLD" and c.tel.in_air() and c.rel_alt() > target - 0.4
    t0 = time.monotonic()
    c.wait(up, 15, "HOLD at the takeoff altitude")
    c.sleep(1.0)
    alt = c.rel_alt()
    c.check(("TAKEOFF", "TAKING_OFF") in seen, f"never TAKEOFF / TAKING_OFF: {sorted(seen)}")
    c.check(abs(alt - target) < 0.25, f"holds at {alt:.2f} m, not {target:g}")
    return f"HOLD at {alt:.2f} m after {time.monotonic() - t0:.1f} s"


@probe("action.land", timeout=30)
def _(c: Ctx):
    """action.land() hovering: accepted, flight mode LAND (landed state LANDING), touches down below the vehicle and
    disarms by itself (COM_DISARM_LAND)."""
    c.takeoff()
    p0 = c.tel.position()
    c.action.land()
    seen = set()

    def down():
        seen.add((c.mode(), name_of(c.tel.landed_state())))
        return c.landed() and not c.tel.armed()
    c.wait(down, 20, "touchdown and disarm")
    p = c.tel.position()
    d = dist_m(p0.latitude_deg, p0.longitude_deg, p.latitude_deg, p.longitude_deg)
    c.check(("LAND", "LANDING") in seen, f"never LAND / LANDING: {sorted(seen)}")
    c.check(d < 1.0, f"landed {d:.1f} m away")
    return f"landed {d:.2f} m from where it hovered, disarmed"


@probe("action.hold", timeout=30)
def _(c: Ctx):
    """action.hold() while descending in LAND: accepted, flight mode HOLD, the vehicle stops and hovers (altitude
    steady within 0.3 m over 2 s)."""
    c.takeoff()
    c.action.land()
    c.wait(lambda: c.mode() == "LAND" and c.tel.velocity_ned().down_m_s > 0.3, 5, "descent in LAND")
    c.action.hold()
    c.wait(lambda: c.mode() == "HOLD", 2, "HOLD")
    c.sleep(1.5)
    a0 = c.rel_alt()
    c.sleep(2.0)
    a1 = c.rel_alt()
    c.check(c.tel.in_air() and abs(a1 - a0) < 0.3, f"altitude {a0:.2f} -> {a1:.2f} m")
    return f"HOLD at {a1:.2f} m"


@probe("action.disarm_in_air", timeout=25)
def _(c: Ctx):
    """action.disarm() in the air: PX4 refuses ('Disarming denied: not landed'): COMMAND_DENIED, still armed, flying."""
    c.takeoff()
    e = expect_refusal(c.action.disarm, ok=(ActionResult.COMMAND_DENIED,))
    c.sleep(0.5)
    c.check(c.tel.armed() and c.tel.in_air(), f"after refusal: {c.state()}")
    return err(e)


@probe("action.return_to_launch", timeout=30)
def _(c: Ctx):
    """action.return_to_launch() from the air 8 m from home (RTL_RETURN_ALT 5, RTL_DESCEND_ALT 3, RTL_LAND_DELAY 0):
    accepted, flight mode RETURN_TO_LAUNCH, flies back, lands at home and disarms."""
    c.set_params(RTL_RETURN_ALT=5.0, RTL_DESCEND_ALT=3.0, RTL_LAND_DELAY=0.0)
    c.takeoff()
    note = ""
    try:  # away from home first (Go to), so that the return is seen
        p = c.tel.position()
        lat, lon = offset(p.latitude_deg, p.longitude_deg, 8.0, 0.0)
        c.action.goto_location(lat, lon, p.absolute_altitude_m, float("nan"))
        c.wait(lambda: c.from_home() > 7.0, 8, "8 m away (Go to)")
    except (MavsdkError, Fail) as e:
        note = f" (could not get away from home first: {e})"
    d0 = c.from_home()
    c.action.return_to_launch()
    c.wait(lambda: c.mode() == "RETURN_TO_LAUNCH", 3, "RETURN_TO_LAUNCH")
    c.wait(lambda: c.landed() and not c.tel.armed(), 20, "landing at home and disarm")
    d = c.from_home()
    c.check(d < 2.0, f"landed {d:.1f} m from home")
    return f"returned from {d0:.1f} m, landed {d:.2f} m from home, disarmed{note}"


@probe("action.goto_location", timeout=30)
def _(c: Ctx):
    """action.goto_location(5 m north, same AMSL altitude): HOLD first, then DO_REPOSITION accepted; flies there and
    holds within 1 m."""
    c.takeoff()
    p = c.tel.position()
    lat, lon = offset(p.latitude_deg, p.longitude_deg, 5.0, 0.0)
    c.action.goto_location(lat, lon, p.absolute_altitude_m, float("nan"))

    def there():
        q = c.tel.position()
        return dist_m(lat, lon, q.latitude_deg, q.longitude_deg) < 1.0
    c.wait(there, 12, "arrival within 1 m")
    c.check(c.mode() == "HOLD" and c.tel.in_air(), c.state())
    return "arrived, HOLD"


@probe("action.do_orbit", timeout=30)
def _(c: Ctx):
    """action.do_orbit(radius 3 m, 1 m/s, center 3 m north, absolute_altitude_m = the current AMSL altitude): accepted
    (PX4's orbit flight task takes COMMAND_INT z as AMSL whatever the frame field); circles the center at ~3 m at
    the altitude it had."""
    c.takeoff()
    p = c.tel.position()
    clat, clon = offset(p.latitude_deg, p.longitude_deg, 3.0, 0.0)
    c.action.do_orbit(3.0, 1.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, clat, clon, p.absolute_altitude_m)

    def altitude_held(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            a = c.tel.position().absolute_altitude_m
            c.check(abs(a - p.absolute_altitude_m) < 1.0,
                    f"orbit altitude not held: {p.absolute_altitude_m:.1f} -> {a:.1f} m AMSL "
                    f"(vertical speed {-c.tel.velocity_ned().down_m_s:+.1f} m/s)")
            c.sleep(0.2)
    altitude_held(2.0)
    start = c.tel.position()
    altitude_held(5.0)
    q = c.tel.position()
    r = dist_m(clat, clon, q.latitude_deg, q.longitude_deg)
    moved = dist_m(start.latitude_deg, start.longitude_deg, q.latitude_deg, q.longitude_deg)
    c.check(abs(r - 3.0) < 1.0 and moved > 2.0, f"radius {r:.1f} m, moved {moved:.1f} m in 5 s ({c.state()})")
    return f"radius {r:.2f} m, {moved:.1f} m along the circle in 5 s"
