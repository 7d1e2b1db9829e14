"""YAML -> Scenario, strictly: unknown keys, wrong types and shapes, and a topology without a
spanning tree from the leader are errors that name the file, the key path and what was expected."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import yaml

from gcs.control import trajectory as traj
from gcs.control.attitude import CommandFilterParams
from gcs.control.graph import Graph
from gcs.control.observer import ObserverGains
from gcs.control.position import ThrustLimits
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains
from gcs.mavlink.endpoint import EndpointError, parse_endpoint
from gcs.mavlink.px4 import swarm_wire_problems
from gcs.mavlink.signing import SigningSpec

from .model import (
    AgentSpec,
    ControlSpec,
    Criteria,
    Home,
    LeaderSpec,
    MavlinkSpec,
    AgentLink,
    NoiseSpec,
    SafetyLimits,
    Scenario,
    ScenarioError,
    ScheduledChange,
    VehicleSpec,
    ZenohSpec,
)
from .topology import TopologyDoc, TopologyError, apply_edit, build

_MISSING = object()


class _Node:
    """A mapping being read; remembers which keys were used so the rest can be reported."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.source, self.path = source, path
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {type(data).__name__}")
        self.data: dict = data
        self.used: set[str] = set()

    def where(self, key: str | None = None) -> str:
        path = f"{self.path}.{key}" if key and self.path else (key or self.path or "<top level>")
        return f"{self.source}: {path}"

    def fail(self, msg: str, key: str | None = None) -> None:
        raise ScenarioError(f"{self.where(key)}: {msg}")

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                self.fail("is required", key)
            return default
        return self.data[key]

    def node(self, key: str, required: bool = False) -> "_Node":
        val = self.raw(key, _MISSING if required else {})
        return _Node(val if val is not None else {}, f"{self.path}.{key}" if self.path else key, self.source)

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False, min_value: float | None = None) -> float:
        val = self.raw(key, default)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            self.fail(f"expected a finite number, got {val!r}", key)
        if positive and not val > 0:
            self.fail(f"expected a number > 0, got {val!r}", key)
        if min_value is not None and val < min_value:
            self.fail(f"expected a number >= {min_value}, got {val!r}", key)
        return float(val)

    def integer(self, key: str, default: Any = _MISSING, *, min_value: int | None = None, max_value: int | None = None) -> int:
        val = self.raw(key, default)
        if isinstance(val, bool) or not isinstance(val, int):
            self.fail(f"expected an integer, got {val!r}", key)
        if (min_value is not None and val < min_value) or (max_value is not None and val > max_value):
            self.fail(f"expected an integer in [{min_value}, {max_value}], got {val}", key)
        return int(val)

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str:
        val = self.raw(key, default)
        if not isinstance(val, str) or not val:
            self.fail(f"expected a non-empty string, got {val!r}", key)
        if choices is not None and val not in choices:
            self.fail(f"expected one of {sorted(choices)}, got {val!r}", key)
        return val

    def vector(self, key: str, default: Any = _MISSING, size: int = 3) -> tuple[float, ...]:
        val = self.raw(key, default)
        if (
            not isinstance(val, (list, tuple))
            or len(val) != size
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in val)
        ):
            self.fail(f"expected a list of {size} finite numbers, got {val!r}", key)
        return tuple(float(x) for x in val)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used)) or "none"
            self.fail(f"unknown key(s) {unknown} (known here: {known})")


def _build(node: _Node, key: str, fn: Callable[..., Any], **kwargs: Any) -> Any:
    """Construct a frozen parameter object, turning its own validation error into a located one."""
    try:
        return fn(**kwargs)
    except (ValueError, TypeError) as exc:
        node.fail(str(exc), key)


def _gains(parent: _Node, key: str, default: TsmcGains) -> TsmcGains:
    n = parent.node(key)
    g = _build(
        parent,
        key,
        TsmcGains,
        alpha=n.number("alpha", default.alpha),
        beta=n.number("beta", default.beta),
        k1=n.number("k1", default.k1),
        k2=n.number("k2", default.k2),
        eps=n.number("eps", default.eps),
    )
    n.finish()
    return g


def _per_axis(n: _Node, key: str, default: tuple[float, ...] | None) -> tuple[float, ...] | None:
    """Optional (roll, pitch, yaw) limits: a list of 3 finite numbers > 0; absent, the default."""
    if key not in n.data:
        n.used.add(key)
        return default
    vals = n.vector(key)
    if not all(v > 0 for v in vals):
        n.fail(f"expected 3 numbers > 0 (roll, pitch, yaw), got {list(vals)}", key)
    return vals


def _vehicle(n: _Node, base: VehicleSpec) -> VehicleSpec:
    m = base.model
    model = _build(
        n,
        None,
        QuadrotorParams,
        mass_kg=n.number("mass_kg", m.mass_kg, positive=True),
        drag_ns_per_m=n.vector("drag_ns_per_m", m.drag_ns_per_m),
        inertia_kgm2=n.vector("inertia_kgm2", m.inertia_kgm2),
        gravity_mps2=m.gravity_mps2,
        hover_thrust=n.number("hover_thrust", m.hover_thrust, positive=True),
        max_torque_nm=n.vector("max_torque_nm", m.max_torque_nm),
    )
    noise_n = n.node("noise")
    noise = NoiseSpec(
        position_m=noise_n.number("position_m", base.noise.position_m, min_value=0),
        velocity_mps=noise_n.number("velocity_mps", base.noise.velocity_mps, min_value=0),
        attitude_rad=noise_n.number("attitude_rad", base.noise.attitude_rad, min_value=0),
        seed=noise_n.integer("seed", base.noise.seed, min_value=0),
    )
    noise_n.finish()
    physics_hz = n.number("physics_hz", base.physics_hz, positive=True)
    attitude_hz = n.number("attitude_hz", base.attitude_hz, positive=True)
    if attitude_hz > physics_hz:
        n.fail(f"attitude_hz ({attitude_hz}) must not exceed physics_hz ({physics_hz})", "attitude_hz")
    spec = VehicleSpec(
        model=model,
        physics_hz=physics_hz,
        attitude_hz=attitude_hz,
        attitude_gains=_gains(n, "attitude_gains", base.attitude_gains),
        command_filter=_build(
            n,
            "command_filter_rad_s",
            CommandFilterParams,
            natural_freq_rad_s=n.number("command_filter_rad_s", base.command_filter.natural_freq_rad_s),
            max_rate_rad_s=_per_axis(n, "command_filter_max_rate_rad_s", base.command_filter.max_rate_rad_s),
            max_accel_rad_s2=_per_axis(n, "command_filter_max_accel_rad_s2", base.command_filter.max_accel_rad_s2),
            accel_authority=base.command_filter.accel_authority,
        ),
        hold_gains=_gains(n, "hold_gains", base.hold_gains),
        offboard_loss_timeout_s=n.number("offboard_loss_timeout_s", base.offboard_loss_timeout_s, positive=True),
        offboard_loss_action=n.string("offboard_loss_action", base.offboard_loss_action, ("hold", "land")),
        land_speed_mps=n.number("land_speed_mps", base.land_speed_mps, positive=True),
        disarm_after_land_s=n.number("disarm_after_land_s", base.disarm_after_land_s, min_value=0),
        disarm_preflight_s=n.number("disarm_preflight_s", base.disarm_preflight_s, positive=True),
        gcs_loss_timeout_s=n.number("gcs_loss_timeout_s", base.gcs_loss_timeout_s, positive=True),
        wind_n=n.vector("wind_n", base.wind_n),
        noise=noise,
    )
    n.finish()
    return spec


def _endpoints(n: _Node, key: str) -> tuple[str, ...]:
    val = n.raw(key, [])
    if not isinstance(val, list) or not all(isinstance(c, str) and "/" in c for c in val):
        n.fail(f"expected a list of Zenoh endpoints like tcp/10.0.0.2:7447, got {val!r}", key)
    return tuple(val)


def _path(n: _Node, key: str) -> str | None:
    val = n.raw(key, None)
    if val is not None and (not isinstance(val, str) or not val):
        n.fail(f"expected a file path, got {val!r}", key)
    return val


def _bool(n: _Node, key: str, default: bool) -> bool:
    val = n.raw(key, default)
    if not isinstance(val, bool):
        n.fail(f"expected true or false, got {val!r}", key)
    return val


def _agent_link(n: _Node) -> AgentLink:
    conn = n.raw("connection", None)
    if conn is not None:
        if not isinstance(conn, str):
            n.fail(f"expected a connection string like udpin:0.0.0.0:14540, got {conn!r}", "connection")
        try:
            parse_endpoint(conn)
        except EndpointError as exc:
            n.fail(str(exc), "connection")
    target = n.raw("target_system", None)
    if target is not None:
        target = n.integer("target_system", min_value=1, max_value=254)
    link = AgentLink(connection=conn, target_system=target,
                     target_component=n.integer("target_component", 1, min_value=0, max_value=255))
    n.finish()
    return link


def _safety(n: _Node, base: SafetyLimits) -> SafetyLimits:
    lo = n.vector("geofence_min_m", base.geofence_min_m)
    hi = n.vector("geofence_max_m", base.geofence_max_m)
    if any(a >= b for a, b in zip(lo, hi)):
        n.fail(f"geofence_min_m {lo} must be below geofence_max_m {hi} on every axis", "geofence_min_m")
    s = SafetyLimits(
        max_tilt_rad=math.radians(n.number("max_tilt_deg", math.degrees(base.max_tilt_rad), positive=True)),
        max_speed_mps=n.number("max_speed_mps", base.max_speed_mps, positive=True),
        ceiling_m=n.number("ceiling_m", base.ceiling_m, positive=True),
        geofence_min_m=lo,
        geofence_max_m=hi,
        action=n.string("action", base.action, ("hold", "land")),
    )
    n.finish()
    return s


def _signing(n: _Node) -> SigningSpec:
    d = SigningSpec()
    key_file = n.raw("key_file", None)
    if key_file is not None and not isinstance(key_file, str):
        n.fail(f"expected a file path, got {key_file!r}", "key_file")
    if "key" in n.data:
        n.fail("the key itself never goes in a scenario file: use key_env or key_file", "key")
    spec = SigningSpec(mode=n.string("mode", d.mode, ("off", "required")), key_env=n.string("key_env", d.key_env),
                       key_file=key_file)
    n.finish()
    return spec


def _trajectory(n: _Node) -> traj.Trajectory:
    kind = n.string("type", choices=("circle", "hold", "waypoints", "figure8"))
    if kind == "circle":
        t: traj.Trajectory = traj.Circle(
            center_m=n.vector("center_m", (0.0, 0.0, 3.0)),
            radius_m=n.number("radius_m", 1.0, min_value=0),
            omega_rad_s=n.number("omega_rad_s", 0.5),
            phase_rad=n.number("phase_rad", 0.0),
        )
    elif kind == "hold":
        t = traj.Hold(position_m=n.vector("position_m"))
    elif kind == "figure8":
        t = traj.FigureEight(
            center_m=n.vector("center_m", (0.0, 0.0, 3.0)),
            amplitude_m=n.number("amplitude_m", 2.0, positive=True),
            omega_rad_s=n.number("omega_rad_s", 0.3, positive=True),
        )
    else:
        pts = n.raw("points_m")
        if not isinstance(pts, list) or not pts:
            n.fail(f"expected a non-empty list of [x, y, z] points, got {pts!r}", "points_m")
        holder = _Node({str(i): p for i, p in enumerate(pts)}, f"{n.path}.points_m", n.source)
        points = tuple(holder.vector(str(i)) for i in range(len(pts)))
        t = _build(
            n,
            None,
            traj.Waypoints,
            points_m=points,
            max_speed_mps=n.number("max_speed_mps", 1.0, positive=True),
            max_accel_mps2=n.number("max_accel_mps2", 0.5, positive=True),
        )
    n.finish()
    return t


def _matrix(n: _Node, key: str, rows: int, cols: int | None) -> np.ndarray:
    val = n.raw(key)
    try:
        arr = np.array(val, dtype=float)
    except (TypeError, ValueError, OverflowError):
        n.fail(f"expected numbers, got {val!r}", key)
    shape = (rows, cols) if cols is not None else (rows,)
    if arr.shape != shape:
        n.fail(f"expected shape {shape} for {rows} agents, got {arr.shape}", key)
    return arr


def topology_from_mapping(data: Any, ids: tuple[int, ...], source: str, path: str = "topology") -> Graph:
    """Parse and validate {W, B} over the agent ids; shared by scenario files and runtime topology documents."""
    n = _Node(data, path, source)
    w = _matrix(n, "W", len(ids), len(ids))
    b = _matrix(n, "B", len(ids), None)
    n.finish()
    graph = Graph(w, b, ids)
    problems = graph.problems()
    if problems:
        n.fail("; ".join(str(p) for p in problems))
    return graph


def _schedule(top: _Node, graph: Graph) -> tuple[ScheduledChange, ...]:
    """Scheduled topology edits, each checked in order as it will be published."""
    raw = top.raw("topology_schedule", [])
    if not isinstance(raw, list):
        top.fail(f"expected a list of {{at_s, ...edit}}, got {raw!r}", "topology_schedule")
    doc = TopologyDoc(1, graph)
    out, last_t = [], -1.0
    for k, entry in enumerate(raw):
        en = _Node(entry, f"topology_schedule[{k}]", top.source)
        at_s = en.number("at_s", min_value=0)
        if at_s < last_t:
            en.fail(f"entries must be in time order ({at_s} after {last_t})", "at_s")
        force = en.raw("force", False)
        if not isinstance(force, bool):
            en.fail(f"expected true or false, got {force!r}", "force")
        edit = {key: val for key, val in entry.items() if key not in ("at_s", "force")}
        try:
            doc = build(apply_edit(doc, edit), graph.ids, version=doc.version + 1, force=force)
        except TopologyError as exc:
            en.fail(str(exc))
        out.append(ScheduledChange(at_s=at_s, edit=edit, force=force))
        last_t = at_s
    return tuple(out)


def apply_overrides(raw: dict, overrides: Iterable[str], source: str) -> dict:
    """Apply `dotted.key=value` overrides (value parsed as YAML) to a raw scenario mapping."""
    for item in overrides:
        if "=" not in item:
            raise ScenarioError(f"{source}: override {item!r}: expected key.path=value")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        cur: Any = raw
        for part in parts[:-1]:
            if isinstance(cur, list) and part.isdigit() and int(part) < len(cur):
                cur = cur[int(part)]
                continue
            if not isinstance(cur, dict):
                raise ScenarioError(f"{source}: override {key}: {part!r} is not a mapping")
            cur = cur.setdefault(part, {})
        if not isinstance(cur, dict):
            raise ScenarioError(f"{source}: override {key}: parent is not a mapping")
        cur[parts[-1]] = yaml.safe_load(value)
    return raw


def parse_scenario(raw: Any, source: str) -> Scenario:
    top = _Node(raw, "", source)
    name = top.string("name")
    gravity = top.number("gravity_mps2", 9.8, positive=True)

    base_vehicle = VehicleSpec(model=QuadrotorParams(gravity_mps2=gravity))
    base_vehicle = _vehicle(top.node("vehicle"), base_vehicle)

    leader_n = top.node("leader", required=True)
    leader = LeaderSpec(
        trajectory=_trajectory(leader_n.node("trajectory", required=True)),
        rate_hz=leader_n.number("rate_hz", 50.0, positive=True),
    )
    leader_n.finish()
    p0_start, _, _ = leader.trajectory.sample(0.0)

    base_safety = _safety(top.node("safety"), SafetyLimits())
    agents_raw = top.raw("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        top.fail(f"expected a non-empty list of agents, got {agents_raw!r}", "agents")
    agents = []
    for k, entry in enumerate(agents_raw):
        an = _Node(entry, f"agents[{k}]", source)
        aid = an.integer("id", min_value=1)
        if aid != k + 1:
            an.fail(f"agent ids must be 1..N in order; expected {k + 1}, got {aid}", "id")
        offset = an.vector("offset_m")
        default_spawn = (offset[0] + p0_start[0], offset[1] + p0_start[1], 0.0)
        spawn = an.vector("spawn_m", default_spawn)
        vehicle = _vehicle(an.node("vehicle"), base_vehicle)
        link = _agent_link(an.node("mavlink"))
        safety = _safety(an.node("safety"), base_safety)
        zconnect = _endpoints(an, "zenoh_connect")
        an.finish()
        agents.append(AgentSpec(id=aid, offset_m=offset, spawn_m=spawn, vehicle=vehicle, link=link, safety=safety,
                                zenoh_connect=zconnect))

    topology = topology_from_mapping(top.raw("topology"), tuple(a.id for a in agents), source)

    cn = top.node("control")
    dc = ControlSpec()
    obs_n = cn.node("observer")
    observer = _build(cn, "observer", ObserverGains, k1=obs_n.number("k1", dc.observer.k1), k2=obs_n.number("k2", dc.observer.k2))
    obs_n.finish()
    limits = _build(
        cn,
        "max_tilt_deg",
        ThrustLimits,
        max_tilt_rad=math.radians(cn.number("max_tilt_deg", math.degrees(dc.limits.max_tilt_rad))),
        max_thrust_fraction=cn.number("max_thrust_fraction", dc.limits.max_thrust_fraction),
    )
    control = ControlSpec(
        rate_hz=cn.number("rate_hz", dc.rate_hz, positive=True),
        observer=observer,
        position_gains=_gains(cn, "position_gains", dc.position_gains),
        limits=limits,
        yaw_rad=math.radians(cn.number("yaw_deg", 0.0)),
        neighbour_timeout_s=cn.number("neighbour_timeout_s", dc.neighbour_timeout_s, positive=True),
        telemetry_hz=cn.number("telemetry_hz", dc.telemetry_hz, positive=True),
        offboard_prestream_s=cn.number("offboard_prestream_s", dc.offboard_prestream_s, min_value=0),
        heartbeat_timeout_s=cn.number("heartbeat_timeout_s", dc.heartbeat_timeout_s, positive=True),
        land_timeout_s=cn.number("land_timeout_s", dc.land_timeout_s, positive=True),
        frame=cn.string("frame", dc.frame, ("origin", "global")),
    )
    cn.finish()

    mn = top.node("mavlink")
    dm = MavlinkSpec()
    mavlink = MavlinkSpec(
        host=mn.string("host", dm.host),
        vehicle_base_port=mn.integer("vehicle_base_port", dm.vehicle_base_port, min_value=1024, max_value=65535),
        gcs_base_port=mn.integer("gcs_base_port", dm.gcs_base_port, min_value=1024, max_value=65535),
        gcs_link=_bool(mn, "gcs_link", dm.gcs_link),
        gcs_link_base_port=mn.integer("gcs_link_base_port", dm.gcs_link_base_port, min_value=1024, max_value=65535),
        gcs_link_remote_port=mn.integer("gcs_link_remote_port", dm.gcs_link_remote_port, min_value=1, max_value=65535),
        signing=_signing(mn.node("signing")),
    )
    mn.finish()

    zn = top.node("zenoh")
    dz = ZenohSpec()
    zenoh_spec = ZenohSpec(
        mode=zn.string("mode", dz.mode, ("peer", "client")),
        listen_host=zn.string("listen_host", dz.listen_host),
        launcher_port=zn.integer("launcher_port", dz.launcher_port, min_value=1024, max_value=65535),
        connect=_endpoints(zn, "connect"),
        credentials_file=_path(zn, "credentials_file"),
        tls_root_ca=_path(zn, "tls_root_ca"),
    )
    if zenoh_spec.mode == "client" and not zenoh_spec.connect and not any(a.zenoh_connect for a in agents):
        zn.fail("client mode needs router endpoints in zenoh.connect", "connect")
    zn.finish()

    crn = top.node("criteria")
    dcr = Criteria()
    criteria = Criteria(
        settle_threshold_m=crn.number("settle_threshold_m", dcr.settle_threshold_m, positive=True),
        settle_by_s=crn.number("settle_by_s", dcr.settle_by_s, min_value=0),
        steady_max_m=crn.number("steady_max_m", dcr.steady_max_m, positive=True),
    )
    crn.finish()

    hn = top.node("home")
    dh = Home()
    home = Home(
        lat_deg=hn.number("lat_deg", dh.lat_deg),
        lon_deg=hn.number("lon_deg", dh.lon_deg),
        alt_m=hn.number("alt_m", dh.alt_m),
    )
    hn.finish()

    schedule = _schedule(top, topology)

    swarm_id = top.string("swarm_id", name)
    if any(c in swarm_id for c in "/*?#$ "):
        top.fail(f"expected a Zenoh key chunk (no / * ? # $ or spaces), got {swarm_id!r}", "swarm_id")
    scenario = Scenario(
        name=name,
        source=source,
        swarm_id=swarm_id,
        duration_s=top.number("duration_s", 30.0, positive=True),
        agents=tuple(agents),
        topology=topology,
        leader=leader,
        control=control,
        mavlink=mavlink,
        zenoh=zenoh_spec,
        criteria=criteria,
        home=home,
        topology_schedule=schedule,
    )
    top.finish()
    return scenario


def check_flyable(scenario: Scenario) -> None:
    """Limits that apply when the swarm runs as MAVLink processes (not to `gcs sim`)."""
    problems = swarm_wire_problems(scenario.n, scenario.mavlink.vehicle_base_port, scenario.mavlink.gcs_base_port)
    if problems:
        raise ScenarioError(f"{scenario.source}: mavlink: " + "; ".join(problems))


def load_scenario(path: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read scenario file: {exc.strerror}") from exc
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML: {exc}") from exc
    if overrides:
        raw = apply_overrides(raw, overrides, source)
    return parse_scenario(raw, source)
