"""Where the web view listens and who may change the swarm from it (pure; no sockets here).

Bound to a loopback name (127.0.0.1, ::1, localhost) the page may edit. Bound to any other address
(even 127.0.0.2, so that tests can exercise it without leaving the machine), the view is read-only
unless the request carries the token printed at start.
"""
from __future__ import annotations

import hmac
import ipaddress
import secrets
import socket
from dataclasses import dataclass

from gcs.errors import InputError

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_LISTEN = f"{DEFAULT_HOST}:{DEFAULT_PORT}"
DEFAULT_FOXGLOVE_LISTEN = f"{DEFAULT_HOST}:{DEFAULT_PORT + 1}"  # `gcs foxglove`, beside the web view
WEB_TOKEN_ENV = "SWARMLINK_WEB_TOKEN"  # how the launcher hands its web child the token (not on the command line)
TOKEN_HEADER = "X-Swarmlink-Token"
OPEN_HOSTS = frozenset({"127.0.0.1", "::1", "localhost"})
TOKEN_BYTES = 18


class ListenError(InputError):
    pass


@dataclass(frozen=True)
class Listen:
    host: str
    port: int
    token: str | None = None  # None: edits are open (loopback); else required

    @property
    def needs_token(self) -> bool:
        return self.host not in OPEN_HOSTS

    @property
    def address(self) -> str:
        """HOST:PORT as --listen takes it."""
        return f"[{self.host}]:{self.port}" if ":" in self.host else f"{self.host}:{self.port}"

    def url(self) -> str:
        host = socket.gethostname() if self.host in ("0.0.0.0", "::") else self.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.port}/" + (f"?token={self.token}" if self.token else "")

    def allows_edit(self, given: str | None) -> bool:
        """May a request carrying `given` change the swarm?"""
        if not self.needs_token:
            return True
        return self.token is not None and given is not None and hmac.compare_digest(self.token, given)


def parse_listen(text: str, token: str | None = None, allow_any_port: bool = False) -> Listen:
    """HOST:PORT (IPv6 as [::1]:PORT); a token is made when the host is not loopback and none is given.
    `allow_any_port`: port 0 (any free one) is accepted."""
    host, sep, port_text = text.strip().rpartition(":")
    if not sep or not host:
        raise ListenError(f"--listen/--web: expected HOST:PORT such as {DEFAULT_LISTEN}, got {text!r}")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        port = int(port_text)
    except ValueError:
        raise ListenError(f"--listen/--web: port {port_text!r} is not a number (in {text!r})") from None
    if not (0 if allow_any_port else 1) <= port < 65536:
        raise ListenError(f"--listen/--web: port {port} is out of range 1..65535")
    if host != "localhost":
        try:
            ipaddress.ip_address(host)
        except ValueError:
            raise ListenError(f"--listen/--web: {host!r} is not an IP address or localhost") from None
    listen = Listen(host, port)
    if not listen.needs_token:
        return listen
    return Listen(host, port, token or secrets.token_urlsafe(TOKEN_BYTES))
