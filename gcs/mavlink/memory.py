"""An in-memory transport: the null implementation of `Transport`, so a MAVLink edge (the vehicle's
server, the agent's link) can be driven in-process by tests, byte for byte, with no socket."""
from __future__ import annotations

from collections import deque

Source = tuple[str, int]
DEFAULT_SOURCE: Source = ("memory", 1)


class MemoryTransport:
    """`deliver` queues what the edge will read; `sent` collects what it wrote (and to whom)."""

    def __init__(self, description: str = "memory", datagram: bool = True) -> None:
        self.description = description
        self.datagram = datagram
        self.errors = 0
        self.inbox: deque[tuple[bytes, object]] = deque()
        self.sent: list[bytes] = []
        self.peer: object | None = None
        self.closed = False

    def deliver(self, data: bytes, source: object = DEFAULT_SOURCE) -> None:
        self.inbox.append((data, source))

    def take_sent(self) -> list[bytes]:
        out, self.sent = self.sent, []
        return out

    def fileno(self) -> int:
        raise OSError("a memory transport is not selectable: drive it with recv()")

    def send(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def recv(self) -> list[tuple[bytes, object]]:
        out = list(self.inbox)
        self.inbox.clear()
        return out

    def reply_to(self, source: object) -> None:
        self.peer = source

    def close(self) -> None:
        self.closed = True
