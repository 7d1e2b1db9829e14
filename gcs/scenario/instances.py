"""Swarm instances: `gcs up --instance K` (or `instance: K` in the scenario) moves every port the swarm binds
or sends to by K * INSTANCE_PORT_STRIDE, the Zenoh launcher port included, so two swarms run side by side on
one machine. Pure. Connection strings written by hand (`agents[k].mavlink.connection`, Zenoh routers) are
addresses of real things and stay as written."""
from __future__ import annotations

from dataclasses import replace

from gcs.mavlink.px4 import INSTANCE_PORT_STRIDE

from .model import AgentSpec, MavlinkSpec, ZenohSpec

MAX_INSTANCE = 400  # 18570 + 400 * 100 + agents stays below 65535


def _move(port: int | None, offset: int) -> int | None:
    return None if port is None else port + offset


def shift_mavlink(m: MavlinkSpec, k: int) -> MavlinkSpec:
    d = k * INSTANCE_PORT_STRIDE
    return replace(m, vehicle_base_port=m.vehicle_base_port + d, gcs_base_port=m.gcs_base_port + d,
                   gcs_link_base_port=m.gcs_link_base_port + d, gcs_link_remote_port=m.gcs_link_remote_port + d,
                   relay_base_port=m.relay_base_port + d)


def shift_zenoh(z: ZenohSpec, k: int) -> ZenohSpec:
    return replace(z, launcher_port=z.launcher_port + k * INSTANCE_PORT_STRIDE)


def shift_agent(a: AgentSpec, k: int) -> AgentSpec:
    d, link = k * INSTANCE_PORT_STRIDE, a.link
    return replace(a, link=replace(link, vehicle_port=_move(link.vehicle_port, d), gcs_port=_move(link.gcs_port, d),
                                   gcs_link_port=_move(link.gcs_link_port, d)))
