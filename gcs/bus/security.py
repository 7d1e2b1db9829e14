"""Zenoh's own security, configured from the scenario: TLS (optionally mutual), and user/password login.

Every process logs in as its role (`agent<i>`, `leader`, `launcher`, `cli`) with the password found
for that user in the credentials file (`user:password` lines, the format of Zenoh's `dictionary_file`);
with mutual TLS it also presents the certificate `zenoh.tls_cert` names for its role. The router's
access control by role is in `acl`.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

from gcs.errors import InputError
from gcs.scenario.credentials import password_of

ROLE_PLACEHOLDER = "{role}"


class SecurityError(InputError):
    pass


def login_settings(credentials_file: str | None, user: str) -> list[tuple[str, Any]]:
    password = password_of(credentials_file, user)
    if password is None:
        return []
    return [("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", password)]


def peer_dictionary(credentials_file: str | None) -> list[tuple[str, Any]]:
    """The logins a peer accepts on links opened towards it: those of the credentials file."""
    if credentials_file is None:
        return []
    return [("transport/auth/usrpwd/dictionary_file", _existing(credentials_file, "zenoh credentials file"))]


def _existing(path: str, what: str) -> str:
    p = Path(path).expanduser()
    if not p.is_file():
        raise SecurityError(f"{what} {path} does not exist")
    return str(p)


def tls_client_settings(root_ca: str | None) -> list[tuple[str, Any]]:
    return [] if root_ca is None else [("transport/link/tls/root_ca_certificate", str(Path(root_ca).expanduser()))]


def tls_listener_settings(cert: str | None, key: str | None) -> list[tuple[str, Any]]:
    if cert is None and key is None:
        return []
    if cert is None or key is None:
        raise SecurityError("a TLS listener needs both a certificate and a private key")
    return [("transport/link/tls/listen_certificate", _existing(cert, "TLS certificate")),
            ("transport/link/tls/listen_private_key", _existing(key, "TLS private key"))]


def mtls_listener_settings(root_ca: str) -> list[tuple[str, Any]]:
    """Require every TLS link opened towards this node to present a certificate signed by `root_ca`."""
    return [("transport/link/tls/root_ca_certificate", _existing(root_ca, "TLS root CA")),
            ("transport/link/tls/enable_mtls", True)]


def tls_connect_identity(cert: str | None, key: str | None) -> list[tuple[str, Any]]:
    """The client certificate this node presents on the TLS links it opens (mutual TLS; Zenoh sends it
    only with enable_mtls set on the connecting side too, measured)."""
    if cert is None and key is None:
        return []
    if cert is None or key is None:
        raise SecurityError("a TLS client certificate needs both zenoh.tls_cert and zenoh.tls_key")
    return [("transport/link/tls/connect_certificate", _existing(cert, "TLS client certificate")),
            ("transport/link/tls/connect_private_key", _existing(key, "TLS client private key")),
            ("transport/link/tls/enable_mtls", True)]


def for_role(template: str | None, role: str) -> str | None:
    """A per-role path: `certs/{role}.pem` -> `certs/agent2.pem`."""
    return None if template is None else template.replace(ROLE_PLACEHOLDER, role)
