"""Zenoh's own security, configured from the scenario: TLS, user/password login, and router ACLs.

Every process logs in as its role (`agent<i>`, `leader`, `launcher`, `cli`, `router`) with the
password found for that user in the credentials file (`user:password` lines, the format of Zenoh's
`dictionary_file`). With the ACL on, the router lets each agent publish only its own keys.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.errors import InputError
from gcs.scenario.credentials import password_of

from . import keys


class SecurityError(InputError):
    pass


def login_settings(credentials_file: str | None, user: str) -> list[tuple[str, Any]]:
    password = password_of(credentials_file, user)
    if password is None:
        return []
    return [("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", password)]


def tls_client_settings(root_ca: str | None) -> list[tuple[str, Any]]:
    return [] if root_ca is None else [("transport/link/tls/root_ca_certificate", str(Path(root_ca).expanduser()))]


def tls_listener_settings(cert: str | None, key: str | None) -> list[tuple[str, Any]]:
    if cert is None and key is None:
        return []
    if cert is None or key is None:
        raise SecurityError("a TLS listener needs both a certificate and a private key")
    return [("transport/link/tls/listen_certificate", str(Path(cert).expanduser())),
            ("transport/link/tls/listen_private_key", str(Path(key).expanduser()))]


_ALL_KINDS = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
              "liveliness_query", "declare_liveliness_subscriber"]
_READ_KINDS = ["declare_subscriber", "query", "liveliness_query", "declare_liveliness_subscriber"]


def acl_config(swarm_id: str, n_agents: int) -> dict[str, Any]:
    """Router access control: deny by default; everyone may read the swarm; each role may write only
    its own keys (agent i: swarm/<id>/agent/i/** and its liveliness tokens)."""
    root = keys.root(swarm_id)
    rules: list[dict[str, Any]] = [
        {"id": "deliver", "permission": "allow", "flows": ["egress"], "messages": _ALL_KINDS, "key_exprs": [f"{root}/**"]},
        {"id": "read", "permission": "allow", "flows": ["ingress"], "messages": _READ_KINDS, "key_exprs": [f"{root}/**"]},
        {"id": "write-leader", "permission": "allow", "flows": ["ingress"], "messages": ["put", "liveliness_token"],
         "key_exprs": [f"{root}/leader/**", f"{root}/alive/leader/**"]},
        {"id": "write-launcher", "permission": "allow", "flows": ["ingress"],
         "messages": ["put", "declare_queryable", "reply"],
         "key_exprs": [keys.start(swarm_id), keys.command(swarm_id), keys.topology(swarm_id), f"{keys.topology(swarm_id)}/**"]},
        {"id": "write-command", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
         "key_exprs": [keys.command(swarm_id)]},  # the web view (logged in as cli) sends Land all / Hold all
    ]
    subjects: list[dict[str, Any]] = [
        {"id": "leader", "usernames": ["leader"]},
        {"id": "launcher", "usernames": ["launcher"]},
        {"id": "cli", "usernames": ["cli"]},
        {"id": "everyone", "usernames": ["launcher", "leader", "cli", "router"] + [f"agent{i}" for i in range(1, n_agents + 1)]},
    ]
    policies: list[dict[str, Any]] = [
        {"rules": ["deliver", "read"], "subjects": ["everyone"]},
        {"rules": ["write-leader"], "subjects": ["leader"]},
        {"rules": ["write-launcher"], "subjects": ["launcher"]},
        {"rules": ["write-command"], "subjects": ["cli"]},
    ]
    for i in range(1, n_agents + 1):
        rules.append({"id": f"write-agent{i}", "permission": "allow", "flows": ["ingress"],
                      "messages": ["put", "liveliness_token"],
                      "key_exprs": [f"{root}/agent/{i}/**", f"{root}/alive/agent/{i}", f"{root}/alive/vehicle/{i}"]})
        subjects.append({"id": f"agent{i}", "usernames": [f"agent{i}"]})
        policies.append({"rules": [f"write-agent{i}"], "subjects": [f"agent{i}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}
