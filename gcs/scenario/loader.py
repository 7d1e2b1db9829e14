"""YAML -> Scenario, strictly: unknown keys, wrong types and shapes, and a topology without a
spanning tree from the leader are errors that name the file, the key path and what was expected."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import yaml

from gcs.control.observer import gain_problems
from gcs.control.quadrotor import QuadrotorParams
from gcs.mavlink.px4 import MAX_VEHICLE_SYSTEM_ID, swarm_wire_problems

from . import instances, sections
from .link_reader import parse_links
from .model import LeaderSpec, SafetyLimits, Scenario, ScenarioError, VehicleSpec
from .reader import Node
from .topology import TopologyDoc, apply_edit, build as build_topology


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
    top = Node(raw, "", source)
    name = top.string("name")
    gravity = top.number("gravity_mps2", 9.8, positive=True)
    base_vehicle = sections.vehicle(top.node("vehicle"), VehicleSpec(model=QuadrotorParams(gravity_mps2=gravity)))
    leader_n = top.node("leader", required=True)
    leader = LeaderSpec(trajectory=sections.trajectory(leader_n.node("trajectory", required=True)),
                        rate_hz=leader_n.number("rate_hz", 50.0, positive=True))
    leader_n.finish()
    p0_start, _, _ = leader.trajectory.sample(0.0)
    agents = sections.agents(top, base_vehicle, sections.safety(top.node("safety"), SafetyLimits()), p0_start)
    topology = sections.topology_from_mapping(top.raw("topology"), tuple(a.id for a in agents), source)
    control = sections.control(top.node("control"))
    mavlink = sections.mavlink(top.node("mavlink"))
    zenoh = sections.zenoh(top.node("zenoh"), agents)
    criteria = sections.criteria(top.node("criteria"))
    home = sections.home(top.node("home"))
    schedule = sections.schedule(top, topology)
    links = parse_links(top.node("links"), topology.ids)
    instance = top.integer("instance", 0, min_value=0, max_value=instances.MAX_INSTANCE)
    if instance:
        mavlink, zenoh = instances.shift_mavlink(mavlink, instance), instances.shift_zenoh(zenoh, instance)
        agents = [instances.shift_agent(a, instance) for a in agents]
    swarm_id = top.string("swarm_id", name)
    if any(c in swarm_id for c in "/*?#$ "):
        top.fail(f"expected a Zenoh key chunk (no / * ? # $ or spaces), got {swarm_id!r}", "swarm_id")
    scenario = Scenario(
        name=name, source=source, swarm_id=swarm_id, duration_s=top.number("duration_s", 30.0, positive=True),
        agents=tuple(agents), topology=topology, leader=leader, control=control, mavlink=mavlink, zenoh=zenoh,
        criteria=criteria, home=home, topology_schedule=schedule, links=links, swarm_instance=instance)
    top.finish()
    _check_observer(scenario)
    return scenario


def _check_observer(scenario: Scenario) -> None:
    """The discrete observer must be stable on the topology and on every scheduled one (control notes:
    forward Euler diverges once k lam dt reaches 2)."""
    c, dt = scenario.control, 1.0 / scenario.control.rate_hz
    problems = gain_problems(scenario.topology.messaging_matrix(), c.observer, dt, c.observer_order)
    if problems:
        raise ScenarioError(f"{scenario.source}: control.observer: " + "; ".join(problems))
    doc = TopologyDoc(1, scenario.topology)
    for k, change in enumerate(scenario.topology_schedule):
        doc = build_topology(apply_edit(doc, change.edit), scenario.ids, version=doc.version + 1, force=change.force)
        gains = [doc.observer_gains.get(a, c.observer) for a in scenario.ids]
        problems = gain_problems(doc.graph.messaging_matrix(), gains, dt, c.observer_order)
        if problems and not doc.cut_off():
            raise ScenarioError(f"{scenario.source}: topology_schedule[{k}]: " + "; ".join(problems))


MAX_PROBLEMS = 5


def check_flyable(scenario: Scenario) -> None:
    """Limits that apply when the swarm runs as MAVLink processes (not to `gcs sim`)."""
    problems = swarm_wire_problems(scenario.n, scenario.mavlink.vehicle_base_port, scenario.mavlink.gcs_base_port)
    too_big = [i for i in scenario.ids if i > MAX_VEHICLE_SYSTEM_ID]
    if too_big and scenario.n <= MAX_VEHICLE_SYSTEM_ID:
        problems.append(f"agent ids {too_big[:5]} are not MAVLink system ids (1..{MAX_VEHICLE_SYSTEM_ID})")
    bound: dict[int, str] = {}
    for a in scenario.agents:
        ep = scenario.endpoints(a.id)
        ports = {ep.vehicle_port: f"agent {a.id}'s vehicle port", ep.gcs_port: f"agent {a.id}'s agent port"}
        if scenario.mavlink.gcs_link:
            ports[scenario.gcs_link_port(a.id)] = f"agent {a.id}'s GCS link port"
        for port, what in ports.items():
            if port in bound and len(problems) < MAX_PROBLEMS:
                problems.append(f"UDP port {port} is both {bound[port]} and {what}")
            bound.setdefault(port, what)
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
