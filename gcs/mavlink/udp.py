"""The UDP transport of both MAVLink edges: the agent's link and the simulated vehicle's server.

One non-blocking socket that sends to a remote and receives on the same socket (MAVSDK and PX4
reply to the source address and port). Who the remote is follows one of three policies:
  FIXED    udpout: always the configured remote
  FOLLOW   udpin: the configured default until a valid frame arrives, then whoever sent it
  ALSO     a PX4 link: the fixed remote port, and also whoever last sent a valid frame (a pymavlink
           script on an ephemeral port), as PX4 answers its `_src_addr`
Only the link decides what "valid" means (it calls `reply_to` after decoding); the transport never
parses.
"""
from __future__ import annotations

import errno
import select
import socket
from enum import Enum

from .endpoint import Address, Endpoint, EndpointError

MAX_DATAGRAM_BYTES = 65535
MAX_DATAGRAMS_PER_RECV = 512  # one recv() call is bounded even under a flood


class PeerPolicy(Enum):
    FIXED = "fixed"
    FOLLOW = "follow"
    ALSO = "also"


class UdpTransport:
    datagram = True

    def __init__(self, bind: Address, remote: Address | None, policy: PeerPolicy, description: str = "") -> None:
        self.description = description or f"udp:{bind[0]}:{bind[1]}"
        self.errors = 0
        self.policy = policy
        self.remote = remote
        self.peer: Address | None = None
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(bind)
        except OSError as exc:
            self._sock.close()
            raise EndpointError(f"{self.description}: cannot bind UDP {bind[0]}:{bind[1]}: {exc.strerror} "
                                "(is another process using the port?)") from exc
        self._sock.setblocking(False)

    @classmethod
    def from_endpoint(cls, ep: Endpoint, default_remote: Address | None = None) -> "UdpTransport":
        """udpin binds HOST:PORT and follows its peer (default_remote until then); udpout sends to HOST:PORT."""
        if ep.kind == "udpin":
            return cls((ep.host, ep.port), default_remote, PeerPolicy.FOLLOW, str(ep))
        local = ep.host if ep.host in ("127.0.0.1", "localhost") else "0.0.0.0"
        try:
            host = socket.gethostbyname(ep.host)  # replies come from an address, not a name
        except OSError as exc:
            raise EndpointError(f"{ep}: cannot resolve {ep.host}: {exc}") from exc
        return cls((local, 0), (host, ep.port), PeerPolicy.FIXED, str(ep))

    @property
    def expected_source(self) -> Address | None:
        """Where the peer must speak from, when we know it in advance (udpout: the configured remote)."""
        return self.remote if self.policy is PeerPolicy.FIXED else None

    @property
    def local_address(self) -> Address:
        host, port = self._sock.getsockname()[:2]
        return host, port

    def fileno(self) -> int:
        return self._sock.fileno()

    def _destinations(self) -> tuple[Address, ...]:
        if self.policy is PeerPolicy.FOLLOW:
            return (self.peer or self.remote,) if (self.peer or self.remote) else ()
        if self.policy is PeerPolicy.ALSO and self.peer is not None and self.peer != self.remote:
            return (self.remote, self.peer) if self.remote else (self.peer,)
        return (self.remote,) if self.remote else ()

    def send(self, data: bytes) -> None:
        for dest in self._destinations():
            try:
                self._sock.sendto(data, dest)
            except OSError:  # unreachable, refused, no buffer space: count it and keep flying
                self.errors += 1

    def recv(self) -> list[tuple[bytes, object]]:
        out: list[tuple[bytes, object]] = []
        while len(out) < MAX_DATAGRAMS_PER_RECV:
            try:
                data, addr = self._sock.recvfrom(MAX_DATAGRAM_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ICMP port unreachable reported on the socket
                if exc.errno not in (errno.ECONNREFUSED,):
                    self.errors += 1
                continue
            out.append((data, addr[:2]))
        return out

    def reply_to(self, source: object) -> None:
        if self.policy is not PeerPolicy.FIXED and isinstance(source, tuple):
            self.peer = source

    def wait(self, timeout_s: float) -> bool:
        """Block until a datagram is waiting or the timeout passes; True if readable."""
        ready, _, _ = select.select([self._sock], [], [], max(0.0, timeout_s))
        return bool(ready)

    def close(self) -> None:
        self._sock.close()
