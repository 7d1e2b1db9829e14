"""The swarm in Foxglove's own schemas, so that Foxglove and Lichtblick show a 3-D view and plots with no setup:
one set of channels on one `foxglove.Context`, which an MCAP file (`run.mcap`), a live WebSocket server
(`gcs up --foxglove`), or both, take as their sink. The frame is Foxglove's `world`: ENU, z up, as Swarmlink's.

Channels (`CHANNELS` names them; `{i}` is an agent id):
- `/agent/{i}/pose` (foxglove.PoseInFrame): the vehicle's pose;
- `/agent/{i}/estimate` (PoseInFrame): its observer's estimate p_hat_i (eq. 8), which tracks its slot;
- `/agent/{i}/state` (JSON): the numbers to plot: position, estimate, slot p0(t) + f_i, attitude and its
  setpoint, thrust, formation and observer errors;
- `/leader` (PoseInFrame): the virtual leader p0(t);
- `/scene` (foxglove.SceneUpdate): vehicles, slots, the leader and the graph's edges, thicker for heavier weights;
- `/topology` (JSON): every topology version: ids, W, B;
- `/links` (JSON): the link statistics of the run."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any, Sequence

import foxglove
import numpy as np
from foxglove.channels import PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import (
    Color,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from gcs.control.graph import Graph

WORLD = "world"
CHANNELS = ("/agent/{i}/pose", "/agent/{i}/estimate", "/agent/{i}/state", "/leader", "/scene", "/topology", "/links")
VEHICLE_SIZE_M = 0.5
SLOT_SIZE_M = 0.25
LEADER_SIZE_M = 0.4
EDGE_WIDTH_M = 0.03  # at weight 1; an edge's thickness is its weight times this
VEHICLE_COLOR = Color(r=0.13, g=0.47, b=0.71, a=1.0)
SLOT_COLOR = Color(r=0.5, g=0.5, b=0.5, a=0.5)
LEADER_COLOR = Color(r=0.84, g=0.15, b=0.16, a=1.0)
EDGE_COLOR = Color(r=0.17, g=0.63, b=0.17, a=0.8)
PIN_COLOR = Color(r=0.84, g=0.15, b=0.16, a=0.5)
IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

STATE_SCHEMA = {
    "type": "object",
    "title": "swarmlink.AgentState",
    "description": "One agent at one instant (SI units, world ENU)",
    "properties": {
        "p": {"type": "array", "description": "position (m)"},
        "p_hat": {"type": "array", "description": "observer estimate of its slot (m, eq. 8)"},
        "slot": {"type": "array", "description": "p0(t) + f_i (m)"},
        "formation_error_m": {"type": "number", "description": "|p_i - f_i - p0(t)| (Def. 1)"},
        "observer_error_m": {"type": "number", "description": "|p_hat_i - f_i - p0(t)|"},
        "eta": {"type": "array", "description": "attitude roll, pitch, yaw (rad, ZYX)"},
        "eta_d": {"type": "array", "description": "attitude setpoint (rad, eq. 19)"},
        "thrust": {"type": "number", "description": "normalised thrust setpoint"},
        "engaged": {"type": "boolean"},
    },
}
DENSE_W_UP_TO = 64  # agents: the topology channel carries W as a matrix too (beyond it, the edges alone)
TOPOLOGY_SCHEMA = {"type": "object", "title": "swarmlink.Topology",
                   "properties": {"version": {"type": "integer"}, "ids": {"type": "array"},
                                  "edges": {"type": "array", "description": "[receiver id, sender id, w_ij > 0]"},
                                  "W": {"type": "array", "description": f"dense W, up to {DENSE_W_UP_TO} agents"},
                                  "B": {"type": "array"}}}


def timestamp(t_ns: int) -> Timestamp:
    return Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def _quat(q_wxyz: Sequence[float] | None) -> Quaternion:
    if q_wxyz is None:
        return IDENTITY
    w, x, y, z = (float(v) for v in q_wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def _pose(t_ns: int, p: Sequence[float], q_wxyz: Sequence[float] | None = None) -> PoseInFrame:
    x, y, z = (float(v) for v in p)
    return PoseInFrame(timestamp=timestamp(t_ns), frame_id=WORLD,
                       pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=_quat(q_wxyz)))


def _point(p: Sequence[float]) -> Point3:
    x, y, z = (float(v) for v in p)
    return Point3(x=x, y=y, z=z)


def _sphere(p: Sequence[float], size: float, color: Color) -> SpherePrimitive:
    x, y, z = (float(v) for v in p)
    return SpherePrimitive(pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=IDENTITY),
                           size=Vector3(x=size, y=size, z=size), color=color)


def _json(v: Any) -> bytes:
    """JSON has no NaN or infinity: a missing number is null (no key holds those words)."""
    text = json.dumps(v)
    if "NaN" in text or "Infinity" in text:
        text = text.replace("-Infinity", "null").replace("Infinity", "null").replace("NaN", "null")
    return text.encode()


@dataclass(frozen=True, kw_only=True)
class AgentSample:
    """One agent at one instant, world ENU (m, rad); None where the source does not have it."""

    agent_id: int
    p: np.ndarray
    q_wxyz: np.ndarray | None  # attitude, body FLU in ENU
    p_hat: np.ndarray
    slot: np.ndarray
    eta: np.ndarray | None = None
    eta_d: np.ndarray | None = None
    thrust: float | None = None
    engaged: bool = True




@dataclass(frozen=True, kw_only=True)
class GraphView:
    """What the scene draws of a topology: ids, its edges (receiver id, sender id, w_ij > 0: the receiver hears the
    sender) and B (pins, in ids order)."""

    version: int
    ids: tuple[int, ...]
    edges: tuple[tuple[int, int, float], ...]
    b: np.ndarray

    @classmethod
    def of(cls, version: int, graph: Graph) -> "GraphView":
        return cls(version=version, ids=graph.ids, edges=tuple((i, j, x) for i, j, x in graph.edges() if x > 0),
                   b=graph.b)


class SwarmChannels:
    def __init__(self, ids: Sequence[int], context: foxglove.Context) -> None:
        self.ids = tuple(ids)
        self._pose = {i: PoseInFrameChannel(f"/agent/{i}/pose", context=context) for i in self.ids}
        self._estimate = {i: PoseInFrameChannel(f"/agent/{i}/estimate", context=context) for i in self.ids}
        self._state = {i: foxglove.Channel(f"/agent/{i}/state", schema=STATE_SCHEMA, context=context)
                       for i in self.ids}
        self._leader = PoseInFrameChannel("/leader", context=context)
        self._scene = SceneUpdateChannel("/scene", context=context)
        self._topology = foxglove.Channel("/topology", schema=TOPOLOGY_SCHEMA, context=context)
        self._links = foxglove.Channel("/links", schema={"type": "object", "title": "swarmlink.LinkStats"},
                                       context=context)

    def agents(self, t_ns: int, samples: Sequence[AgentSample], leader_p: np.ndarray) -> None:
        """Every agent's channels and the leader, at one instant (a channel nobody takes is skipped: a live
        server with no client builds no message)."""
        for s in samples:
            i = s.agent_id
            if self._pose[i].has_sinks():
                self._pose[i].log(_pose(t_ns, s.p, s.q_wxyz), log_time=t_ns)
            if self._estimate[i].has_sinks():
                self._estimate[i].log(_pose(t_ns, s.p_hat), log_time=t_ns)
            if self._state[i].has_sinks():
                p, p_hat, slot = s.p.tolist(), s.p_hat.tolist(), s.slot.tolist()
                state = {"p": p, "p_hat": p_hat, "slot": slot, "formation_error_m": math.dist(p, slot),
                         "observer_error_m": math.dist(p_hat, slot),
                         "eta": None if s.eta is None else s.eta.tolist(),
                         "eta_d": None if s.eta_d is None else s.eta_d.tolist(),
                         "thrust": None if s.thrust is None else float(s.thrust), "engaged": bool(s.engaged)}
                self._state[i].log(_json(state), log_time=t_ns)
        if self._leader.has_sinks():
            self._leader.log(_pose(t_ns, leader_p), log_time=t_ns)

    def scene(self, t_ns: int, samples: Sequence[AgentSample], leader_p: np.ndarray, graph: GraphView) -> None:
        """The 3-D picture: vehicles, slots, the leader, and the edges j -> i of the graph (and the pins)."""
        if not self._scene.has_sinks():
            return
        where = {s.agent_id: np.asarray(s.p, dtype=float) for s in samples}
        stamp = timestamp(t_ns)
        entities = [SceneEntity(timestamp=stamp, frame_id=WORLD, id="vehicles",
                                spheres=[_sphere(s.p, VEHICLE_SIZE_M, VEHICLE_COLOR) for s in samples],
                                texts=[TextPrimitive(pose=Pose(position=Vector3(x=float(s.p[0]), y=float(s.p[1]),
                                                                                z=float(s.p[2]) + 0.5),
                                                               orientation=IDENTITY),
                                                     billboard=True, font_size=14.0, scale_invariant=True,
                                                     color=VEHICLE_COLOR, text=str(s.agent_id)) for s in samples]),
                    SceneEntity(timestamp=stamp, frame_id=WORLD, id="slots",
                                spheres=[_sphere(s.slot, SLOT_SIZE_M, SLOT_COLOR) for s in samples]),
                    SceneEntity(timestamp=stamp, frame_id=WORLD, id="leader",
                                spheres=[_sphere(leader_p, LEADER_SIZE_M, LEADER_COLOR)])]
        lines = [LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=EDGE_WIDTH_M * float(w),
                               points=[_point(where[j]), _point(where[i])], color=EDGE_COLOR)
                 for i, j, w in graph.edges if i in where and j in where]
        for r, i in enumerate(graph.ids):
            if i in where and graph.b[r] > 0:
                lines.append(LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=EDGE_WIDTH_M * float(
                    graph.b[r]), points=[_point(leader_p), _point(where[i])], color=PIN_COLOR))
        entities.append(SceneEntity(timestamp=stamp, frame_id=WORLD, id="graph",
                                    metadata=[], lines=lines))
        self._scene.log(SceneUpdate(entities=entities), log_time=t_ns)

    def topology(self, t_ns: int, graph: GraphView) -> None:
        doc = {"version": graph.version, "ids": list(graph.ids), "edges": [list(e) for e in graph.edges],
               "B": graph.b.tolist()}
        if len(graph.ids) <= DENSE_W_UP_TO:
            doc["W"] = Graph.from_edges(graph.ids, graph.edges, {}).w.tolist()
        self._topology.log(doc, log_time=t_ns)

    def links(self, t_ns: int, stats: dict) -> None:
        self._links.log(_json(stats), log_time=t_ns)

    def close(self) -> None:
        for ch in (*self._pose.values(), *self._estimate.values(), *self._state.values(),
                   self._leader, self._scene, self._topology, self._links):
            ch.close()

