"""Zenoh session configuration: explicit loopback endpoints, no multicast scouting.

Every process listens on its own ephemeral port and dials the launcher's fixed endpoint (plus any
routers the scenario names); gossip then builds the full peer mesh.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import zenoh

from gcs.scenario.model import ZenohSpec


@dataclass(frozen=True)
class SessionSpec:
    mode: str = "peer"  # peer | client | router
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
    connect: tuple[str, ...] = ()
    extra: tuple[tuple[str, Any], ...] = ()  # (json5 path, value) pairs, e.g. TLS or auth settings


def session_spec_for(spec: ZenohSpec, *, launcher: bool = False, extra_connect: tuple[str, ...] = ()) -> SessionSpec:
    """The session of a swarm process: the launcher listens on the fixed port, others dial it."""
    fixed = f"tcp/{spec.listen_host}:{spec.launcher_port}"
    if launcher:
        return SessionSpec(mode=spec.mode if spec.mode != "client" else "peer", listen=(fixed,), connect=spec.connect)
    if spec.mode == "client":
        return SessionSpec(mode="client", listen=(), connect=spec.connect + extra_connect or (fixed,))
    return SessionSpec(mode="peer", listen=(f"tcp/{spec.listen_host}:0",), connect=(fixed,) + spec.connect + extra_connect)


def zenoh_config(spec: SessionSpec) -> zenoh.Config:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(spec.mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(spec.listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(spec.connect)))
    for key, value in spec.extra:
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def open_session(spec: SessionSpec) -> zenoh.Session:
    """Open a session; use it as a context manager so it is always closed."""
    return zenoh.open(zenoh_config(spec))
