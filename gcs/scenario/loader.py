"""YAML -> Scenario, strictly: unknown keys, wrong types and shapes, and a topology without a
spanning tree from the leader are errors that name the file, the key path and what was expected."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from gcs.control.quadrotor import QuadrotorParams
from gcs.mavlink.px4 import MAX_VEHICLE_SYSTEM_ID, swarm_wire_problems
from gcs.runtime import collector_paused

from . import instances, read_graph, read_run, read_swarm
from .read_links import parse_links
from .model import LeaderSpec, SafetyLimits, Scenario, ScenarioError, VehicleSpec
from .reader import Node, Source
from .yaml_document import read_document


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
    base_vehicle = read_swarm.vehicle(top.node("vehicle"), VehicleSpec(model=QuadrotorParams(gravity_mps2=gravity)))
    leader_n = top.node("leader", required=True)
    leader = LeaderSpec(trajectory=read_swarm.trajectory(leader_n.node("trajectory", required=True)),
                        rate_hz=leader_n.number("rate_hz", 50.0, positive=True))
    leader_n.finish()
    p0_start, _, _ = leader.trajectory.sample(0.0)
    base_safety = read_swarm.safety(top.node("safety"), SafetyLimits())
    agents = read_swarm.agents(top, base_vehicle, base_safety, p0_start)
    read_graph.check_separation(top, agents, base_safety.min_separation_m)
    control = read_swarm.control(top.node("control"))
    topology = read_graph.topology_from_mapping(top.raw("topology"), tuple(a.id for a in agents), source,
                                              offsets=np.array([a.offset_m for a in agents], dtype=float))
    read_graph.check_observer_stable(top, topology, control)
    mavlink = read_swarm.mavlink(top.node("mavlink"))
    zenoh = read_swarm.zenoh(top.node("zenoh"), agents)
    criteria = read_swarm.criteria(top.node("criteria"))
    home = read_swarm.home(top.node("home"))
    schedule = read_graph.schedule(top, topology, control)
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
        criteria=criteria, home=home, topology_schedule=schedule, links=links, sim=read_run.sim(top.node("sim")),
        preflight=read_run.preflight(top.node("preflight")), start=read_run.start(top.node("start")),
        supervision=read_run.supervision(top.node("supervision")),
        swarm_instance=instance)
    top.finish()
    return scenario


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
    with collector_paused():  # a large file's nodes, all alive until the load ends, are not scanned again
        return _load(Path(path), overrides)


def _load(path: Path, overrides: Iterable[str]) -> Scenario:
    source = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{source}: cannot read scenario file: {exc.strerror}") from exc
    try:
        raw, positions = read_document(text, source)
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: not valid YAML: {exc}") from exc
    if overrides:
        raw = apply_overrides(raw, overrides, source)
    return parse_scenario(raw, Source(source, positions))
