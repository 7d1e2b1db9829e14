"""The info and telemetry probes: what PX4 reports about itself (AUTOPILOT_VERSION, FLIGHT_INFORMATION) and what it
streams on the ground, disarmed (position, home, attitude, health, battery, GPS, ...), and the telemetry.set_rate_*
calls (SET_MESSAGE_INTERVAL), each counted on the wire."""
from __future__ import annotations

import math
import time

from mavsdk import MavsdkError
from mavsdk.plugins.telemetry import FixType

from .core import Ctx, dist_m, name_of, probe


# --- info -----------------------------------------------------------------------------------------------------
def _info(c: Ctx, fn):
    return c.wait(lambda: _try(fn), 5, f"{fn.__name__} answer")


def _try(fn):
    try:
        return fn()
    except MavsdkError:
        return None


@probe("info.get_version")
def _(c: Ctx):
    """info.get_version(): PX4 v1.15.x or v1.16.x (AUTOPILOT_VERSION flight_sw_version), version type RELEASE,
    the flight stack's git hash."""
    v = _info(c, c.info.get_version)
    s = (f"v{v.flight_sw_major}.{v.flight_sw_minor}.{v.flight_sw_patch} {name_of(v.flight_sw_version_type)}, "
         f"git {v.flight_sw_git_hash}")
    c.check(v.flight_sw_major == 1 and v.flight_sw_minor in (15, 16), f"reports {s}")
    c.check(name_of(v.flight_sw_version_type) == "RELEASE" and v.flight_sw_git_hash.strip("0"), f"reports {s}")
    return s


@probe("info.get_identification")
def _(c: Ctx):
    """info.get_identification(): answered from AUTOPILOT_VERSION, with a hardware uid (uid2) or legacy uid."""
    i = _info(c, c.info.get_identification)
    c.check(i.legacy_uid or i.hardware_uid.strip("0"), f"no uid: {i}")
    return f"legacy_uid {i.legacy_uid}, hardware_uid {i.hardware_uid}"


@probe("info.get_product")
def _(c: Ctx):
    """info.get_product(): answered (PX4 SITL reports vendor/product id 0, names 'undefined')."""
    p = _info(c, c.info.get_product)
    return f"vendor {p.vendor_id} '{p.vendor_name}', product {p.product_id} '{p.product_name}'"


@probe("info.subscribe_flight_information")
def _(c: Ctx):
    """info flight information: PX4 sends FLIGHT_INFORMATION when MAVSDK asks for it (time since boot, flight uid)."""
    got = []
    h = c.info.subscribe_flight_information(lambda fi, _ud: got.append(fi))
    try:
        c.wait(lambda: got, 6, "FLIGHT_INFORMATION")
    finally:
        c.info.unsubscribe_flight_information(h)
    return f"time_boot_ms {got[-1].time_boot_ms}, flight_uid {got[-1].flight_uid}"


# --- telemetry (on the ground, disarmed) ----------------------------------------------------------------------
@probe("telemetry.position")
def _(c: Ctx):
    """telemetry.position() on the ground: at home (GLOBAL_POSITION_INT), relative altitude ~0, AMSL = home's."""
    p, h = c.tel.position(), c.tel.home()
    d = dist_m(h.latitude_deg, h.longitude_deg, p.latitude_deg, p.longitude_deg)
    c.check(d < 1.0 and abs(p.relative_altitude_m) < 0.3 and abs(p.absolute_altitude_m - h.absolute_altitude_m) < 0.5,
            f"{p} vs home {h.latitude_deg}, {h.longitude_deg}, {h.absolute_altitude_m}")
    return f"{p.latitude_deg:.7f}, {p.longitude_deg:.7f}, {p.absolute_altitude_m:.2f} m AMSL, {d:.2f} m from home"


@probe("telemetry.home")
def _(c: Ctx):
    """telemetry.home(): HOME_POSITION set at the boot position (finite lat/lon/alt, local 0,0,0)."""
    h = c.tel.home()
    c.check(all(math.isfinite(x) for x in (h.latitude_deg, h.longitude_deg, h.absolute_altitude_m))
            and abs(h.latitude_deg) > 1e-6, f"{h}")
    return f"{h.latitude_deg:.7f}, {h.longitude_deg:.7f}, {h.absolute_altitude_m:.2f} m"


@probe("telemetry.attitude_euler")
def _(c: Ctx):
    """telemetry.attitude_euler() at rest: level (|roll|, |pitch| < 2 deg), a finite yaw."""
    a = c.tel.attitude_euler()
    c.check(abs(a.roll_deg) < 2 and abs(a.pitch_deg) < 2 and math.isfinite(a.yaw_deg), f"{a}")
    return f"roll {a.roll_deg:.2f}, pitch {a.pitch_deg:.2f}, yaw {a.yaw_deg:.1f} deg"


@probe("telemetry.velocity_ned")
def _(c: Ctx):
    """telemetry.velocity_ned() at rest: ~0 m/s."""
    v = c.tel.velocity_ned()
    s = math.sqrt(v.north_m_s ** 2 + v.east_m_s ** 2 + v.down_m_s ** 2)
    c.check(s < 0.2, f"{v}")
    return f"|v| {s:.3f} m/s"


@probe("telemetry.health")
def _(c: Ctx):
    """telemetry.health(): gyro/accel/mag calibrated, local/global/home position ok, armable (PX4 SITL ready)."""
    h = c.tel.health()
    bad = [k for k, v in vars(h).items() if v is False]
    c.check(not bad, f"not ok: {', '.join(bad)}")
    return "all 7 flags true"


@probe("telemetry.health_all_ok")
def _(c: Ctx):
    """telemetry.health_all_ok(): True on a ready PX4 SITL vehicle."""
    c.check(c.tel.health_all_ok(), "False")
    return "True"


@probe("telemetry.battery")
def _(c: Ctx):
    """telemetry.battery(): BATTERY_STATUS with a voltage and a remaining percentage in (0, 100]."""
    b = c.tel.battery()
    c.check(b.voltage_v > 1 and 0 < b.remaining_percent <= 100, f"{b}")
    return f"{b.voltage_v:.2f} V, {b.remaining_percent:.0f} %"


@probe("telemetry.flight_mode")
def _(c: Ctx):
    """telemetry.flight_mode() after boot on the ground (no RC): HOLD."""
    m = c.mode()
    c.check(m == "HOLD", m)
    return m


@probe("telemetry.armed")
def _(c: Ctx):
    """telemetry.armed() after boot: False."""
    c.check(c.tel.armed() is False, "armed")
    return "False"


@probe("telemetry.in_air")
def _(c: Ctx):
    """telemetry.in_air() on the ground: False."""
    c.check(c.tel.in_air() is False, "in air")
    return "False"


@probe("telemetry.landed_state")
def _(c: Ctx):
    """telemetry.landed_state() on the ground: ON_GROUND (EXTENDED_SYS_STATE)."""
    s = name_of(c.tel.landed_state())
    c.check(s == "ON_GROUND", s)
    return s


@probe("telemetry.gps_info")
def _(c: Ctx):
    """telemetry.gps_info(): a 3D fix (or better) with >= 6 satellites (PX4 SITL's simulated GPS)."""
    g = c.tel.gps_info()
    c.check(g.fix_type >= FixType.FIX_3D and g.num_satellites >= 6, f"{name_of(g.fix_type)}, {g.num_satellites} sats")
    return f"{name_of(g.fix_type)}, {g.num_satellites} satellites"


@probe("telemetry.rc_status")
def _(c: Ctx):
    """telemetry.rc_status() with no RC (SITL, COM_RC_IN_MODE): not available, never was."""
    r = c.tel.rc_status()
    c.check(not r.is_available and not r.was_available_once, f"{r}")
    return "no RC"


@probe("telemetry.status_text", timeout=15)
def _(c: Ctx):
    """telemetry status_text: arming and disarming on the ground make PX4 say so in STATUSTEXT."""
    texts: list[str] = []
    h = c.tel.subscribe_status_text(lambda st, _ud: texts.append(st.text))
    try:
        c.arm()
        c.action.disarm()
        c.wait(lambda: not c.tel.armed(), 3, "disarm")
        c.wait(lambda: texts, 3, "STATUSTEXT")
    finally:
        c.tel.unsubscribe_status_text(h)
    return "; ".join(texts)


@probe("telemetry.unix_epoch_time")
def _(c: Ctx):
    """telemetry.unix_epoch_time(): the vehicle's UTC clock (SYSTEM_TIME), within 5 s of ours."""
    t = c.tel.unix_epoch_time() / 1e6
    c.check(abs(t - time.time()) < 5, f"{t:.0f} vs {time.time():.0f}")
    return f"{t - time.time():+.2f} s"


@probe("telemetry.altitude")
def _(c: Ctx):
    """telemetry.altitude(): ALTITUDE with AMSL = home's and relative ~0 on the ground."""
    a, h = c.tel.altitude(), c.tel.home()
    c.check(abs(a.altitude_amsl_m - h.absolute_altitude_m) < 1 and abs(a.altitude_relative_m) < 0.5, f"{a}")
    return f"AMSL {a.altitude_amsl_m:.2f} m, relative {a.altitude_relative_m:.2f} m"


@probe("telemetry.imu")
def _(c: Ctx):
    """telemetry.imu() at rest (HIGHRES_IMU): specific force ~(0, 0, -g) FRD, ~0 rates."""
    i = c.tel.imu()
    a, w = i.acceleration_frd, i.angular_velocity_frd
    c.check(abs(a.down_m_s2 + 9.81) < 0.5 and abs(a.forward_m_s2) < 0.5 and abs(a.right_m_s2) < 0.5
            and max(abs(w.forward_rad_s), abs(w.right_rad_s), abs(w.down_rad_s)) < 0.05, f"{i}")
    return f"accel down {a.down_m_s2:.2f} m/s^2"


@probe("telemetry.position_velocity_ned")
def _(c: Ctx):
    """telemetry.position_velocity_ned() on the ground: LOCAL_POSITION_NED ~0 (origin where PX4 booted)."""
    pv = c.ned()
    p = pv.position
    c.check(math.hypot(p.north_m, p.east_m) < 0.5 and abs(p.down_m) < 0.3, f"{p}")
    return f"N {p.north_m:.2f} E {p.east_m:.2f} D {p.down_m:.2f} m"


@probe("telemetry.get_gps_global_origin")
def _(c: Ctx):
    """telemetry.get_gps_global_origin(): PX4 answers (GPS_GLOBAL_ORIGIN) with the EKF origin at the boot spot."""
    o, h = c.tel.get_gps_global_origin(), c.tel.home()
    d = dist_m(h.latitude_deg, h.longitude_deg, o.latitude_deg, o.longitude_deg)
    c.check(d < 1.0, f"{o} ({d:.1f} m from home)")
    return f"{o.latitude_deg:.7f}, {o.longitude_deg:.7f}, {o.altitude_m:.2f} m"


# set_rate_*: what MAVSDK's call asks for (SET_MESSAGE_INTERVAL), and PX4's onboard-link default to restore
_RATES = [
    ("position", "GLOBAL_POSITION_INT", 50.0),
    ("home", "HOME_POSITION", 0.5),
    ("landed_state", "EXTENDED_SYS_STATE", 5.0),
    ("gps_info", "GPS_RAW_INT", 10.0),
    ("scaled_imu", "SCALED_IMU", 0.0),
]


def _rate_probe(attr: str, msg: str, default_hz: float) -> None:
    def fn(c: Ctx):
        setter = getattr(c.tel, f"set_rate_{attr}")
        setter(4.0)
        try:
            hz = c.count_messages(msg, 2.0)
        finally:
            try:
                setter(default_hz)
            except Exception:  # noqa: BLE001
                pass
        c.check(2.5 <= hz <= 6.0, f"accepted, but {msg} arrives at {hz:.1f} Hz")
        return f"{msg} at {hz:.1f} Hz"
    fn.__doc__ = (f"telemetry.set_rate_{attr}(4 Hz): PX4 accepts SET_MESSAGE_INTERVAL for {msg} and streams it "
                  f"at ~4 Hz")
    probe(f"telemetry.set_rate_{attr}")(fn)


for _a, _m, _d in _RATES:
    _rate_probe(_a, _m, _d)
