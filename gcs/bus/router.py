"""`gcs router`: a Zenoh session in router mode (what zenohd does, without plugins), with optional
TLS (and mutual TLS), user/password login and the swarm's access-control rules by role.

With a users file the router also logs in itself, as `--name` (`router` or `router-<name>`) with that
user's password from the same file, so routers that all require logins can mesh. Zenoh checks a login
only on the accepting side, so a router with an ACL connects to other routers over TLS and recognises
them by their certificates' common names (measured: over tcp/ both ACLs refuse each other, 0 of 5).
The ACL trusts the router users it finds in the users file with forwarded traffic (see `acl`)."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gcs.runtime import StopFlag
from gcs.scenario.credentials import read_credentials
from gcs.scenario.model import Scenario

from .acl import ROUTER_USER, acl_config, is_router_user
from .security import SecurityError, mtls_listener_settings, tls_client_settings, tls_connect_identity, tls_listener_settings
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
    mtls: bool = False  # require a client certificate signed by the scenario's zenoh.tls_root_ca
    name: str = ROUTER_USER  # this router's login (and, with mTLS, its certificate's common name)


def _login(spec: RouterSpec) -> tuple[list[tuple[str, Any]], tuple[str, ...]]:
    """This router's usrpwd settings and every router user of the users file."""
    if spec.users_file is None:
        return [], ()
    path = Path(spec.users_file).expanduser()
    if not path.is_file():
        raise SecurityError(f"users file {spec.users_file} does not exist")
    users = read_credentials(str(path))
    routers = tuple(sorted(u for u in users if is_router_user(u)))
    settings: list[tuple[str, Any]] = [("transport/auth/usrpwd/dictionary_file", str(path))]
    if spec.name in users:
        settings += [("transport/auth/usrpwd/user", spec.name), ("transport/auth/usrpwd/password", users[spec.name])]
    elif spec.connect:
        raise SecurityError(f"users file {spec.users_file} has no entry for this router ({spec.name!r}): "
                            f"add `{spec.name}:<password>` so it can log in to the routers it connects to")
    return settings, routers


def router_session_spec(scenario: Scenario, spec: RouterSpec) -> SessionSpec:
    if not is_router_user(spec.name):
        raise SecurityError(f"router name {spec.name!r}: expected {ROUTER_USER!r} or {ROUTER_USER}-<name>")
    extra = tls_listener_settings(spec.tls_cert, spec.tls_key) + tls_client_settings(scenario.zenoh.tls_root_ca)
    if spec.mtls:
        if scenario.zenoh.tls_root_ca is None:
            raise SecurityError("--mtls needs zenoh.tls_root_ca in the scenario: the CA that signs every certificate")
        if spec.tls_cert is None:
            raise SecurityError("--mtls needs --tls-cert and --tls-key (this router's certificate)")
        extra += mtls_listener_settings(scenario.zenoh.tls_root_ca) + tls_connect_identity(spec.tls_cert, spec.tls_key)
    login, routers = _login(spec)
    extra += login
    if spec.acl:
        if spec.users_file is None:
            raise SecurityError("--acl needs --users-file: the rules name the users that log in")
        plain = [e for e in spec.connect if not e.startswith("tls/")]
        if plain:
            raise SecurityError(
                f"--acl with --connect {plain[0]}: Zenoh checks a login only on the side that accepts a link, so "
                "this router could not tell the router it connects to from anyone else and its ACL would refuse "
                "everything from it; connect over tls/ (the other router's certificate, CN router or router-<name>, "
                "is checked against zenoh.tls_root_ca)")
        extra.append(("access_control", acl_config(scenario.swarm_id, scenario.ids, routers or (spec.name,), spec.mtls)))
    return SessionSpec(mode="router", listen=spec.listen, connect=spec.connect, extra=tuple(extra))


def run_router(scenario: Scenario, spec: RouterSpec, stop: StopFlag) -> int:
    with open_session(router_session_spec(scenario, spec)) as session:
        log.info("router %s (%s) listening on %s%s%s%s", session.info.zid(), spec.name, ", ".join(spec.listen),
                 f", connected to {', '.join(spec.connect)}" if spec.connect else "",
                 " with access control" if spec.acl else "", ", client certificates required" if spec.mtls else "")
        while not stop.is_set():
            stop.wait(POLL_S)
    return 0
