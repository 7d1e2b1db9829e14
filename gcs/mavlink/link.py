"""One UDP MAVLink 2 endpoint per vehicle, with a non-blocking reader.

The link packs and parses with pymavlink's sans-IO codec; the socket is the only I/O. `poll()`
drains every datagram that is waiting and returns the parsed messages from the target system;
malformed frames are dropped and counted, frames from other systems are counted and ignored.
"""
from __future__ import annotations

import errno
import logging
import socket
from dataclasses import dataclass, field

from .px4 import mavlink2, new_codec

log = logging.getLogger(__name__)
_MAX_DATAGRAM = 65535


@dataclass
class LinkCounters:
    received: int = 0
    sent: int = 0
    bad_data: int = 0  # malformed, bad CRC, unknown id
    foreign: int = 0  # from another system id

    @property
    def dropped(self) -> int:
        return self.bad_data


@dataclass
class UdpLink:
    """Bind `local`, send to `remote`; replies go to wherever the vehicle last spoke from."""

    local: tuple[str, int]
    remote: tuple[str, int]
    system_id: int
    component_id: int
    target_system: int
    counters: LinkCounters = field(default_factory=LinkCounters)

    def __post_init__(self) -> None:
        self._codec = new_codec(self.system_id, self.component_id)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(self.local)
        except OSError as exc:
            self._sock.close()
            raise OSError(exc.errno, f"cannot bind MAVLink UDP {self.local[0]}:{self.local[1]}: {exc.strerror}") from exc
        self._sock.setblocking(False)

    def fileno(self) -> int:
        return self._sock.fileno()

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        try:
            self._sock.sendto(msg.pack(self._codec), self.remote)
            self.counters.sent += 1
        except OSError as exc:  # e.g. ECONNREFUSED from an earlier datagram: keep flying
            if exc.errno not in (errno.ECONNREFUSED, errno.EAGAIN):
                raise

    def poll(self) -> list["mavlink2.MAVLink_message"]:
        out: list[mavlink2.MAVLink_message] = []
        while True:
            try:
                data, addr = self._sock.recvfrom(_MAX_DATAGRAM)
            except BlockingIOError:
                return out
            except OSError as exc:
                if exc.errno == errno.ECONNREFUSED:
                    continue
                raise
            try:
                msgs = self._codec.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - any parser failure is a malformed datagram
                self.counters.bad_data += 1
                continue
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    self.counters.bad_data += 1
                    continue
                if msg.get_srcSystem() != self.target_system:
                    self.counters.foreign += 1
                    continue
                self.counters.received += 1
                self.remote = addr
                out.append(msg)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> "UdpLink":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def mav(self) -> "mavlink2.MAVLink":
        """The codec, to build messages: link.mav.heartbeat_encode(...)."""
        return self._codec
