"""`gcs router`: a Zenoh session in router mode (what zenohd does, without plugins), with optional
TLS, user/password login and the swarm's access-control rules."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario

from .security import SecurityError, acl_config, tls_client_settings, tls_listener_settings
from .session import SessionSpec, open_session

log = logging.getLogger(__name__)
POLL_S = 0.2


@dataclass(frozen=True)
class RouterSpec:
    listen: tuple[str, ...]
    connect: tuple[str, ...] = ()
    acl: bool = False
    users_file: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None


def router_session_spec(scenario: Scenario, spec: RouterSpec) -> SessionSpec:
    extra = tls_listener_settings(spec.tls_cert, spec.tls_key) + tls_client_settings(scenario.zenoh.tls_root_ca)
    if spec.users_file is not None:
        if not Path(spec.users_file).expanduser().is_file():
            raise SecurityError(f"users file {spec.users_file} does not exist")
        extra.append(("transport/auth/usrpwd/dictionary_file", str(Path(spec.users_file).expanduser())))
    if spec.acl:
        if spec.users_file is None:
            raise SecurityError("--acl needs --users-file: the rules name the users that log in")
        extra.append(("access_control", acl_config(scenario.swarm_id, scenario.n)))
    return SessionSpec(mode="router", listen=spec.listen, connect=spec.connect, extra=tuple(extra))


def run_router(scenario: Scenario, spec: RouterSpec, stop: StopFlag) -> int:
    with open_session(router_session_spec(scenario, spec)) as session:
        log.info("router %s listening on %s%s%s", session.info.zid(), ", ".join(spec.listen),
                 f", connected to {', '.join(spec.connect)}" if spec.connect else "",
                 " with access control" if spec.acl else "")
        while not stop.is_set():
            stop.wait(POLL_S)
    return 0
