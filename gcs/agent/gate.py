"""The preflight gate of one vehicle as pure checks, the rows of QGroundControl's checklist for a swarm: what the
agent saw of its vehicle (`GateFacts`) against what the scenario needs of it (`GateNeeds`), one `GateCheck` per
row. A failed row refuses the flight before anything arms; a warning is listed and does not block. Every
sentence names the check, the value seen and the value wanted."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from gcs.bus.start_messages import GateCheck
from gcs.mavlink.px4 import mavlink2
from gcs.scenario.model import AgentSpec, Scenario

OFFBOARD_LOSS_ACTIONS = {"land": 4, "hold": 5}  # COM_OBL_RC_ACT: 4 Land, 5 Hold
RC_IN_MODE_NONE = 4  # COM_RC_IN_MODE 4: no manual control expected (a swarm flown without RC)
PARAM_TOLERANCE_S = 0.05  # COM_OF_LOSS_T compared to this
QUADROTOR = mavlink2.MAV_TYPE_QUADROTOR
OTHER_MULTIROTORS = {mavlink2.MAV_TYPE_HEXAROTOR, mavlink2.MAV_TYPE_OCTOROTOR, mavlink2.MAV_TYPE_TRICOPTER,
                     mavlink2.MAV_TYPE_COAXIAL, mavlink2.MAV_TYPE_DODECAROTOR}
# The parameters the gate reads; the first four are needed (unread: refused), the others are checked when read.
NEEDED_PARAMS = ("MAV_SYS_ID", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER")
CHECKED_PARAMS = ("COM_RC_IN_MODE", "COM_DISARM_PRFLT", "GF_ACTION", "GF_MAX_HOR_DIST", "GF_MAX_VER_DIST")
GATE_PARAMS = NEEDED_PARAMS + CHECKED_PARAMS
_E = mavlink2
ESTIMATOR_NEEDS = {  # ESTIMATOR_STATUS.flags a frame needs (PX4's EKF2 sets them when the estimate is valid)
    "origin": _E.ESTIMATOR_ATTITUDE | _E.ESTIMATOR_VELOCITY_HORIZ | _E.ESTIMATOR_VELOCITY_VERT
    | _E.ESTIMATOR_POS_HORIZ_REL | _E.ESTIMATOR_POS_VERT_ABS,
    "global": _E.ESTIMATOR_ATTITUDE | _E.ESTIMATOR_VELOCITY_HORIZ | _E.ESTIMATOR_VELOCITY_VERT
    | _E.ESTIMATOR_POS_HORIZ_ABS | _E.ESTIMATOR_POS_VERT_ABS,
}
ESTIMATOR_ERRORS = _E.ESTIMATOR_GPS_GLITCH | _E.ESTIMATOR_ACCEL_ERROR
REACH_SAMPLE_S = 0.25  # the leader's trajectory is sampled this often for how far the flight goes


@dataclass(frozen=True, kw_only=True)
class GateNeeds:
    """What the scenario needs of one vehicle."""

    system_id: int
    component_id: int
    frame: str  # origin | global: which position stream and which estimate
    position_rate_hz: float  # asked of the vehicle (control.telemetry_hz)
    min_position_rate_hz: float
    min_battery: float  # 0..1
    hover_thrust: float  # vehicle.hover_thrust
    hover_thrust_tolerance: float
    offboard_loss_timeout_s: float  # vehicle.offboard_loss_timeout_s
    offboard_loss_action: str  # hold | land
    reach_horizontal_m: float  # the farthest the flight takes it from its home (spawn point), horizontally
    reach_up_m: float  # and above it
    engage_s: float  # from arming to the synchronised start, about: a shorter COM_DISARM_PRFLT is a warning

    @classmethod
    def of(cls, scenario: Scenario, spec: AgentSpec, target_system: int, target_component: int) -> "GateNeeds":
        c, pf = scenario.control, scenario.preflight
        horizontal, up = flight_reach(scenario, spec)
        return cls(system_id=target_system, component_id=target_component, frame=c.frame,
                   position_rate_hz=c.telemetry_hz, min_position_rate_hz=pf.min_position_rate_hz,
                   min_battery=pf.min_battery, hover_thrust=spec.vehicle.model.hover_thrust,
                   hover_thrust_tolerance=pf.hover_thrust_tolerance,
                   offboard_loss_timeout_s=spec.vehicle.offboard_loss_timeout_s,
                   offboard_loss_action=spec.vehicle.offboard_loss_action, reach_horizontal_m=horizontal,
                   reach_up_m=up, engage_s=c.offboard_prestream_s + 2.0)


@dataclass(frozen=True, kw_only=True)
class GateFacts:
    """What the agent saw of its vehicle while the gate ran (None: never seen)."""

    heartbeat: bool
    autopilot: int | None = None
    vehicle_type: int | None = None
    flight_sw_version: int | None = None
    position_rate_hz: float | None = None  # measured over the gate's window; None: no sample at all
    sensors: tuple[int, int, int] | None = None  # present, enabled, healthy (SYS_STATUS)
    estimator_flags: int | None = None
    gps_fix: int | None = None
    gps_satellites: int | None = None
    battery: float | None = None
    params: Mapping[str, float] = field(default_factory=dict)
    heartbeat_problem: str = ""  # why no HEARTBEAT came (what the link saw instead)


def flight_reach(scenario: Scenario, spec: AgentSpec) -> tuple[float, float]:
    """(horizontal, up): how far from its spawn point the flight takes the agent's slot f_i + p0(t), as PX4's
    geofence measures it from home."""
    t = np.arange(0.0, scenario.duration_s + REACH_SAMPLE_S, REACH_SAMPLE_S)
    traj = scenario.leader.trajectory
    slots = np.array([traj.sample(float(x))[0] for x in t]) + np.asarray(spec.offset_m)
    d = slots - np.asarray(spec.spawn_m)
    return float(np.max(np.hypot(d[:, 0], d[:, 1]))), float(max(np.max(d[:, 2]), 0.0))


def _version(v: int | None) -> str:
    """PX4's flight_sw_version: major, minor, patch in the top three bytes."""
    return "" if not v else f" v{(v >> 24) & 0xFF}.{(v >> 16) & 0xFF}.{(v >> 8) & 0xFF}"


def _enum_name(enum: str, value: int | None) -> str:
    entry = mavlink2.enums.get(enum, {}).get(value) if value is not None else None
    return entry.name if entry is not None else str(value)


_BIT_PREFIXES = ("MAV_SYS_STATUS_SENSOR_", "MAV_SYS_STATUS_", "ESTIMATOR_")


def _bits(enum: str, mask: int) -> list[str]:
    """The names of the single-bit entries of `enum` set in `mask`, short and lower case (3d_gyro, pos_horiz_rel)."""
    names = []
    for bit, entry in sorted(mavlink2.enums.get(enum, {}).items()):
        if bit and mask & bit and bit & (bit - 1) == 0:
            name = entry.name
            for prefix in _BIT_PREFIXES:
                if name.startswith(prefix):
                    name = name[len(prefix):]
                    break
            names.append(name.lower())
    return names


def _check(name: str, ok: bool, seen: str, wanted: str, sentence: str, warn_only: bool = False) -> GateCheck:
    if ok:
        return GateCheck(name, "pass", seen, wanted)
    return GateCheck(name, "warn" if warn_only else "fail", seen, wanted, sentence)


def heartbeat_check(n: GateNeeds, f: GateFacts) -> GateCheck:
    if not f.heartbeat:
        return GateCheck("heartbeat", "fail", "none", f"system {n.system_id}",
                         f.heartbeat_problem or f"no HEARTBEAT from system {n.system_id}")
    kind = "quadrotor" if f.vehicle_type == QUADROTOR else _enum_name("MAV_TYPE", f.vehicle_type).replace(
        "MAV_TYPE_", "").lower()
    pilot = "PX4" if f.autopilot == mavlink2.MAV_AUTOPILOT_PX4 else _enum_name("MAV_AUTOPILOT", f.autopilot)
    seen = f"{pilot}{_version(f.flight_sw_version)} {kind}, sysid {n.system_id} compid {n.component_id}"
    if f.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
        return GateCheck("heartbeat", "fail", seen, "autopilot PX4",
                         f"HEARTBEAT autopilot is {pilot} ({f.autopilot}), wanted PX4 ({mavlink2.MAV_AUTOPILOT_PX4}): "
                         "its offboard semantics differ (ArduPilot reads thrust as a climb rate)")
    if f.vehicle_type == QUADROTOR:
        return GateCheck("heartbeat", "pass", seen, "PX4 quadrotor")
    if f.vehicle_type in OTHER_MULTIROTORS:
        return GateCheck("heartbeat", "warn", seen, "PX4 quadrotor",
                         f"HEARTBEAT type is {kind}: the controllers model a quadrotor (eqs. 1-4); a {kind} flies "
                         "on attitude and thrust too, check vehicle.hover_thrust and the gains on a single vehicle first")
    return GateCheck("heartbeat", "fail", seen, "PX4 quadrotor",
                     f"HEARTBEAT type is {kind}, wanted a multirotor (the swarm flies attitude and thrust setpoints)")


def position_check(n: GateNeeds, f: GateFacts) -> GateCheck:
    stream = "GLOBAL_POSITION_INT" if n.frame == "global" else "LOCAL_POSITION_NED"
    wanted = f">= {n.min_position_rate_hz:g} Hz (asked {n.position_rate_hz:g} Hz)"
    if not f.position_rate_hz:
        return GateCheck("position", "fail", f"no {stream}", wanted,
                         f"no {stream} came after it was asked for at {n.position_rate_hz:g} Hz: is the vehicle's "
                         "position estimate valid (GPS, vision or motion capture)?")
    seen = f"{stream} {f.position_rate_hz:.0f} Hz"
    if f.position_rate_hz < n.min_position_rate_hz:
        return GateCheck("position", "fail", seen, wanted,
                         f"{stream} arrives at {f.position_rate_hz:.1f} Hz, at least {n.min_position_rate_hz:g} Hz "
                         "is needed (preflight.min_position_rate_hz): raise the link's stream rate or its baud rate")
    return _check("position", f.position_rate_hz >= 0.9 * n.position_rate_hz, seen, wanted,
                  f"{stream} arrives at {f.position_rate_hz:.1f} Hz of the {n.position_rate_hz:g} Hz asked "
                  "(control.telemetry_hz): the delay compensation works from older samples", warn_only=True)


def health_check(f: GateFacts) -> GateCheck:
    if f.sensors is None:
        return GateCheck("health", "warn", "no SYS_STATUS", "every enabled sensor healthy",
                         "no SYS_STATUS came: the sensors' health could not be checked")
    present, enabled, healthy = f.sensors
    bad = _bits("MAV_SYS_STATUS_SENSOR", present & enabled & ~healthy)
    seen = "healthy" if not bad else "unhealthy: " + ", ".join(bad)
    return _check("health", not bad, seen, "every enabled sensor healthy",
                  f"SYS_STATUS reports {', '.join(bad)} unhealthy"
                  + (" (the vehicle's own pre-arm checks fail: its STATUSTEXT says why)" if "prearm_check" in bad
                     else ""))


def estimator_check(n: GateNeeds, f: GateFacts) -> GateCheck:
    wanted = "attitude, velocity, " + ("global" if n.frame == "global" else "local") + " position"
    if f.estimator_flags is None:
        return GateCheck("estimator", "warn", "no ESTIMATOR_STATUS", wanted,
                         "no ESTIMATOR_STATUS came: the estimate's validity could not be checked")
    missing = _bits("ESTIMATOR_STATUS_FLAGS", ESTIMATOR_NEEDS[n.frame] & ~f.estimator_flags)
    errors = _bits("ESTIMATOR_STATUS_FLAGS", f.estimator_flags & ESTIMATOR_ERRORS)
    if missing or errors:
        what = (f"lacks {', '.join(missing)}" if missing else "") + ("; " if missing and errors else "") + (
            f"reports {', '.join(errors)}" if errors else "")
        return GateCheck("estimator", "fail", what, wanted, f"ESTIMATOR_STATUS {what}: the position estimate "
                         f"is not good enough to fly the formation in the {n.frame} frame")
    return GateCheck("estimator", "pass", "valid", wanted)


def gps_check(n: GateNeeds, f: GateFacts) -> GateCheck:
    seen = "no GPS_RAW_INT" if f.gps_fix is None else (
        f"{_enum_name('GPS_FIX_TYPE', f.gps_fix).replace('GPS_FIX_TYPE_', '').lower()}, {f.gps_satellites} satellites")
    if n.frame != "global":
        return GateCheck("gps", "pass", seen, "not needed (control.frame origin)")
    return _check("gps", f.gps_fix is not None and f.gps_fix >= mavlink2.GPS_FIX_TYPE_3D_FIX, seen, "3D fix",
                  f"GPS is {seen}, control.frame global needs a 3D fix")


def battery_check(n: GateNeeds, f: GateFacts) -> GateCheck:
    wanted = f">= {100 * n.min_battery:.0f} %"
    if f.battery is None:
        return GateCheck("battery", "warn", "unknown", wanted, "the battery's charge is unknown (SYS_STATUS -1)")
    seen = f"{100 * f.battery:.0f} %"
    if f.battery < n.min_battery:
        return GateCheck("battery", "fail", seen, wanted,
                         f"battery at {seen}, at least {100 * n.min_battery:.0f} % is needed (preflight.min_battery)")
    return _check("battery", f.battery >= 2 * n.min_battery, seen, wanted, f"battery at {seen} is low",
                  warn_only=True)


def _unread(name: str, wanted: str, needed: bool) -> GateCheck:
    return GateCheck(name, "fail" if needed else "warn", "not read", wanted,
                     f"{name} could not be read (PARAM_REQUEST_READ got no answer)"
                     + ("" if needed else ": not checked"))


def param_checks(n: GateNeeds, f: GateFacts) -> list[GateCheck]:
    p = f.params
    out = []
    action = OFFBOARD_LOSS_ACTIONS[n.offboard_loss_action]
    needed = {
        "MAV_SYS_ID": (str(n.system_id), lambda x: int(x) == n.system_id,
                       lambda x: f"MAV_SYS_ID is {int(x)}, the scenario flies it as system {n.system_id} "
                                 "(agents[k].id or agents[k].mavlink.target_system)"),
        "COM_OF_LOSS_T": (f"{n.offboard_loss_timeout_s:g} s",
                          lambda x: abs(x - n.offboard_loss_timeout_s) <= PARAM_TOLERANCE_S,
                          lambda x: f"COM_OF_LOSS_T is {x:g} s, the scenario wants {n.offboard_loss_timeout_s:g} s "
                                    "(vehicle.offboard_loss_timeout_s): the swarm's outage handling counts on it"),
        "COM_OBL_RC_ACT": (f"{action} ({n.offboard_loss_action})", lambda x: int(x) == action,
                           lambda x: f"COM_OBL_RC_ACT is {int(x)}, the scenario wants {action} "
                                     f"({n.offboard_loss_action} on offboard loss, vehicle.offboard_loss_action)"),
    }
    for name, (wanted, ok, sentence) in needed.items():
        if name not in p:
            out.append(_unread(name, wanted, True))
        else:
            shown = f"{p[name]:g}" + (" s" if name == "COM_OF_LOSS_T" else "")
            out.append(_check(name, ok(p[name]), shown, wanted, sentence(p[name])))
    tol = n.hover_thrust_tolerance
    wanted = f"{n.hover_thrust:g} +- {tol:g}"
    if "MPC_THR_HOVER" not in p:
        out.append(_unread("MPC_THR_HOVER", wanted, True))
    else:
        x = p["MPC_THR_HOVER"]
        off = abs(x - n.hover_thrust)
        sentence = (f"MPC_THR_HOVER is {x:g}, vehicle.hover_thrust is {n.hover_thrust:g}: the agent normalises its "
                    "thrust by the scenario's value, so the vehicle would climb or sink")
        out.append(GateCheck("MPC_THR_HOVER", "pass" if off <= tol else "warn" if off <= 2 * tol else "fail",
                             f"{x:g}", wanted, "" if off <= tol else sentence))
    out += _optional_param_checks(n, p)
    return out


def _optional_param_checks(n: GateNeeds, p: Mapping[str, float]) -> list[GateCheck]:
    out = []
    if "COM_RC_IN_MODE" not in p:
        out.append(_unread("COM_RC_IN_MODE", str(RC_IN_MODE_NONE), False))
    else:
        x = int(p["COM_RC_IN_MODE"])
        out.append(_check("COM_RC_IN_MODE", x == RC_IN_MODE_NONE, str(x), f"{RC_IN_MODE_NONE} (no RC)",
                          f"COM_RC_IN_MODE is {x}: PX4 then expects manual control (RC or a joystick) and may refuse "
                          f"to arm or fail over without it; {RC_IN_MODE_NONE} flies without", warn_only=True))
    if "COM_DISARM_PRFLT" in p:
        x = p["COM_DISARM_PRFLT"]
        out.append(_check("COM_DISARM_PRFLT", x <= 0 or x >= n.engage_s, f"{x:g} s", f">= {n.engage_s:g} s",
                          f"COM_DISARM_PRFLT is {x:g} s: the vehicle may disarm on the ground before the swarm takes "
                          "off", warn_only=True))
    out.append(geofence_check(n, p))
    return out


def geofence_check(n: GateNeeds, p: Mapping[str, float]) -> GateCheck:
    reach = f"{n.reach_horizontal_m:.1f} m out, {n.reach_up_m:.1f} m up"
    if "GF_ACTION" not in p:
        return _unread("GF_ACTION", f"off, or beyond {reach}", False)
    action = int(p["GF_ACTION"])
    if action == 0:
        return GateCheck("geofence", "pass", "off (GF_ACTION 0)", f"off, or beyond {reach}")
    hor, ver = p.get("GF_MAX_HOR_DIST", 0.0), p.get("GF_MAX_VER_DIST", 0.0)
    seen = (f"GF_ACTION {action}, GF_MAX_HOR_DIST {hor:g} m, GF_MAX_VER_DIST {ver:g} m")
    cut = []
    if hor > 0 and hor < n.reach_horizontal_m:
        cut.append(f"GF_MAX_HOR_DIST {hor:g} m is inside the flight, which goes {n.reach_horizontal_m:.1f} m from home")
    if ver > 0 and ver < n.reach_up_m:
        cut.append(f"GF_MAX_VER_DIST {ver:g} m is below the flight, which climbs {n.reach_up_m:.1f} m")
    return _check("geofence", not cut, seen, f"beyond {reach}", "; ".join(cut) + ": the vehicle would fail over")


def evaluate(n: GateNeeds, f: GateFacts) -> tuple[GateCheck, ...]:
    """Every row of the gate, in the order a ground station shows them."""
    hb = heartbeat_check(n, f)
    if not f.heartbeat:
        return (hb,)
    return (hb, position_check(n, f), health_check(f), estimator_check(n, f), gps_check(n, f),
            battery_check(n, f), *param_checks(n, f))


def sentence(checks: tuple[GateCheck, ...], state: str = "fail") -> str:
    """One sentence of every check in `state`: what the coordinator prints for a vehicle."""
    return "; ".join(c.sentence for c in checks if c.state == state)


