"""The sections of a scenario file that say what the swarm is and flies (vehicles, agents, safety, leader, control,
MAVLink, Zenoh, criteria, home), each read into its typed spec (see `model`) with the reader's located errors. The
graph is read in `read_graph`, the links in `read_links`, how the swarm is run in `read_run`."""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from gcs.control import trajectory as traj
from gcs.control.attitude import CommandFilterParams
from gcs.control.observer import ORDERS, ObserverGains
from gcs.control.position import ThrustLimits
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains
from gcs.mavlink.endpoint import EndpointError, parse_endpoint
from gcs.mavlink.signing import SigningSpec

from .model import (
    MAX_YAW_DEG,
    AgentLink,
    AgentSpec,
    ControlSpec,
    Criteria,
    DelayCompensation,
    Home,
    MavlinkSpec,
    NoiseSpec,
    SafetyLimits,
    VehicleSpec,
    ZenohSpec,
)
from .read_events import active_log
from .reader import Node, boolean, build, endpoints, path

def _read_gains(parent: Node, key: str, n: Node, default: TsmcGains) -> TsmcGains:
    return build(
        parent,
        key,
        TsmcGains,
        alpha=n.number("alpha", default.alpha),
        beta=n.number("beta", default.beta),
        k1=n.number("k1", default.k1),
        k2=n.number("k2", default.k2),
        eps=n.number("eps", default.eps),
    )


def _gains(parent: Node, key: str, default: TsmcGains) -> TsmcGains:
    n = parent.node(key)
    g = _read_gains(parent, key, n, default)
    n.finish()
    return g


def _per_axis(n: Node, key: str, default: tuple[float, ...] | None) -> tuple[float, ...] | None:
    """Optional (roll, pitch, yaw) limits: a list of 3 finite numbers > 0; absent, the default."""
    if key not in n.data:
        n.used.add(key)
        return default
    vals = n.vector(key)
    if not all(v > 0 for v in vals):
        n.fail(f"expected 3 numbers > 0 (roll, pitch, yaw), got {list(vals)}", key)
    return vals


def vehicle(n: Node, base: VehicleSpec) -> VehicleSpec:
    m = base.model
    model = build(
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
        command_filter=build(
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
        position_estimate=boolean(n, "position_estimate", base.position_estimate),
    )
    n.finish()
    return spec


def _agent_link(n: Node) -> AgentLink:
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
    ports = {key: n.integer(key, None, min_value=1024, max_value=65535) if n.raw(key, None) is not None else None
             for key in ("vehicle_port", "gcs_port", "gcs_link_port")}
    link = AgentLink(connection=conn, target_system=target,
                     target_component=n.integer("target_component", 1, min_value=0, max_value=255), **ports)
    n.finish()
    return link


def safety(n: Node, base: SafetyLimits) -> SafetyLimits:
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
        min_separation_m=n.number("min_separation_m", base.min_separation_m, min_value=0),
    )
    n.finish()
    return s


def _signing(n: Node) -> SigningSpec:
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


def trajectory(n: Node) -> traj.Trajectory:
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
        holder = Node({str(i): p for i, p in enumerate(pts)}, f"{n.path}.points_m", n.source)
        points = tuple(holder.vector(str(i)) for i in range(len(pts)))
        t = build(
            n,
            None,
            traj.Waypoints,
            points_m=points,
            max_speed_mps=n.number("max_speed_mps", 1.0, positive=True),
            max_accel_mps2=n.number("max_accel_mps2", 0.5, positive=True),
        )
    n.finish()
    return t


def _observer(cn: Node, dc: ControlSpec) -> tuple[ObserverGains, int]:
    n = cn.node("observer")
    order = n.raw("order", dc.observer_order)
    if isinstance(order, bool) or order not in ORDERS:
        n.fail(f"expected one of {', '.join(map(str, ORDERS))}, got {order!r}", "order")
    d = dc.observer
    gains = build(n, None, ObserverGains, k1=n.number("k1", d.k1, positive=True), k2=n.number("k2", d.k2, positive=True),
                  k3=n.number("k3", d.k3, positive=True))
    n.finish()
    return gains, int(order)


def _position_gains(cn: Node, dc: ControlSpec) -> tuple[TsmcGains, bool]:
    """The position TSMC gains and, beside them, the feed-forward switch (eq. 15 has no such term)."""
    n = cn.node("position_gains")
    gains = _read_gains(cn, "position_gains", n, dc.position_gains)
    feedforward = boolean(n, "feedforward", dc.feedforward)
    n.finish()
    return gains, feedforward


def yaw_deg(cn: Node) -> float:
    """The formation's yaw (deg), within a full turn either way."""
    yaw = cn.number("yaw_deg", 0.0)
    if abs(yaw) > MAX_YAW_DEG:
        cn.fail(f"expected a yaw within +-{MAX_YAW_DEG:g} degrees, got {yaw!r}", "yaw_deg")
    return yaw


def control(cn: Node) -> ControlSpec:
    dc = ControlSpec()
    observer, order = _observer(cn, dc)
    position_gains, feedforward = _position_gains(cn, dc)
    limits = build(
        cn,
        "max_tilt_deg",
        ThrustLimits,
        max_tilt_rad=math.radians(cn.number("max_tilt_deg", math.degrees(dc.limits.max_tilt_rad))),
        max_thrust_fraction=cn.number("max_thrust_fraction", dc.limits.max_thrust_fraction),
    )
    spec = ControlSpec(
        rate_hz=cn.number("rate_hz", dc.rate_hz, positive=True),
        observer=observer,
        observer_order=order,
        position_gains=position_gains,
        feedforward=feedforward,
        limits=limits,
        yaw_rad=math.radians(yaw_deg(cn)),
        neighbour_timeout_s=cn.number("neighbour_timeout_s", dc.neighbour_timeout_s, positive=True),
        telemetry_hz=cn.number("telemetry_hz", dc.telemetry_hz, positive=True),
        offboard_prestream_s=cn.number("offboard_prestream_s", dc.offboard_prestream_s, min_value=0),
        heartbeat_timeout_s=cn.number("heartbeat_timeout_s", dc.heartbeat_timeout_s, positive=True),
        land_timeout_s=cn.number("land_timeout_s", dc.land_timeout_s, positive=True),
        frame=cn.string("frame", dc.frame, ("origin", "global")),
        delay_compensation=_delay_compensation(cn, dc.delay_compensation),
        resume=cn.string("resume", dc.resume, ("auto", "hold")),
    )
    cn.finish()
    return spec


def _delay_compensation(cn: Node, d: DelayCompensation) -> DelayCompensation:
    """`delay_compensation: off | on` or a mapping {enabled, bandwidth_rad_s, covered_s, gain_floor}."""
    raw = cn.raw("delay_compensation", None)
    if raw is None or isinstance(raw, bool):
        return DelayCompensation(enabled=d.enabled if raw is None else raw)
    n = cn.node("delay_compensation")
    bandwidth = n.raw("bandwidth_rad_s", None)
    spec = DelayCompensation(
        enabled=boolean(n, "enabled", d.enabled),
        bandwidth_rad_s=None if bandwidth is None else n.number("bandwidth_rad_s", positive=True),
        covered_s=n.number("covered_s", d.covered_s, positive=True),
        gain_floor=n.number("gain_floor", d.gain_floor, positive=True),
    )
    if spec.gain_floor > 1:
        n.fail(f"expected a scale in (0, 1], got {spec.gain_floor}", "gain_floor")
    n.finish()
    return spec


def mavlink(mn: Node) -> MavlinkSpec:
    dm = MavlinkSpec()
    spec = MavlinkSpec(
        host=mn.string("host", dm.host),
        listen_host=mn.string("listen_host", None) if mn.raw("listen_host", None) is not None else None,
        remote_host=mn.string("remote_host", None) if mn.raw("remote_host", None) is not None else None,
        vehicle_base_port=mn.integer("vehicle_base_port", dm.vehicle_base_port, min_value=1024, max_value=65535),
        gcs_base_port=mn.integer("gcs_base_port", dm.gcs_base_port, min_value=1024, max_value=65535),
        gcs_link=boolean(mn, "gcs_link", dm.gcs_link),
        gcs_link_base_port=mn.integer("gcs_link_base_port", dm.gcs_link_base_port, min_value=1024, max_value=65535),
        gcs_link_remote_port=mn.integer("gcs_link_remote_port", dm.gcs_link_remote_port, min_value=1, max_value=65535),
        relay_base_port=mn.integer("relay_base_port", dm.relay_base_port, min_value=1024, max_value=65535),
        signing=_signing(mn.node("signing")),
    )
    mn.finish()
    return spec


def zenoh(zn: Node, agents: list[AgentSpec]) -> ZenohSpec:
    dz = ZenohSpec()
    spec = ZenohSpec(
        mode=zn.string("mode", dz.mode, ("peer", "client")),
        listen_host=zn.string("listen_host", dz.listen_host),
        launcher_port=zn.integer("launcher_port", dz.launcher_port, min_value=1024, max_value=65535),
        connect=endpoints(zn, "connect"),
        credentials_file=path(zn, "credentials_file"),
        tls_root_ca=path(zn, "tls_root_ca"),
        tls_cert=path(zn, "tls_cert"),
        tls_key=path(zn, "tls_key"),
    )
    if (spec.tls_cert is None) != (spec.tls_key is None):
        zn.fail("a client certificate needs both tls_cert and tls_key", "tls_cert" if spec.tls_cert is None else "tls_key")
    if spec.tls_cert is not None and spec.tls_root_ca is None:
        zn.fail("a client certificate needs tls_root_ca (the CA the routers' certificates are checked against)", "tls_root_ca")
    if spec.mode == "client" and not spec.connect and not any(a.zenoh_connect for a in agents):
        zn.fail("client mode needs router endpoints in zenoh.connect", "connect")
    zn.finish()
    return spec


def criteria(crn: Node) -> Criteria:
    dcr = Criteria()
    spec = Criteria(
        settle_threshold_m=crn.number("settle_threshold_m", dcr.settle_threshold_m, positive=True),
        settle_by_s=crn.number("settle_by_s", dcr.settle_by_s, min_value=0),
        steady_max_m=crn.number("steady_max_m", dcr.steady_max_m, positive=True),
    )
    crn.finish()
    return spec


def home(hn: Node) -> Home:
    dh = Home()
    spec = Home(lat_deg=hn.number("lat_deg", dh.lat_deg), lon_deg=hn.number("lon_deg", dh.lon_deg),
                alt_m=hn.number("alt_m", dh.alt_m))
    hn.finish()
    return spec


def agents(top: Node, base_vehicle: VehicleSpec, base_safety: SafetyLimits, p0_start: np.ndarray) -> list[AgentSpec]:
    agents_raw = top.raw("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        top.fail(f"expected a non-empty list of agents, got {agents_raw!r}", "agents")
    out: list[AgentSpec] = []
    seen: set[int] = set()
    absent: dict[str, Any] = {}  # what an agent's own section reads as when it is left out: the same for all

    def section(an: Node, key: str, read: Callable[[Node], Any]) -> Any:
        if key in an.data or active_log() is not None:  # given (or the reference is being recorded): read it
            return read(an.node(key))
        an.used.add(key)
        if key not in absent:
            absent[key] = read(an.node(key))
        return absent[key]

    for k, entry in enumerate(agents_raw):
        an = Node(entry, f"agents[{k}]", top.source)
        aid = an.integer("id", min_value=1)  # the vehicle's MAVLink system id (1-254 to fly: loader.check_flyable)
        if aid in seen:
            an.fail(f"agent id {aid} is used twice (ids are the vehicles' system ids: unique)", "id")
        seen.add(aid)
        offset = an.vector("offset_m")
        default_spawn = (offset[0] + p0_start[0], offset[1] + p0_start[1], 0.0)
        spawn = an.vector("spawn_m", default_spawn)
        spec = section(an, "vehicle", lambda n: vehicle(n, base_vehicle))
        link = section(an, "mavlink", _agent_link)
        limits = section(an, "safety", lambda n: safety(n, base_safety))
        zconnect = endpoints(an, "zenoh_connect")
        an.finish()
        out.append(AgentSpec(id=aid, offset_m=offset, spawn_m=spawn, vehicle=spec, link=link, safety=limits,
                             zenoh_connect=zconnect))
    return out

