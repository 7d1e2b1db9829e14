"""The agent's MAVLink endpoint: a transport, the shared sans-IO codec, and a non-blocking reader.

`poll()` drains everything waiting and returns the decoded messages from the target system; dropped
frames are counted by reason, frames from other systems are counted and ignored. Every frame in and
out can be recorded to a standard .tlog (8-byte big-endian microseconds, then the frame), readable
by pymavlink's mavlogdump.py and MAVExplorer.
"""
from __future__ import annotations

import io
import select
import struct
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Callable

from .codec import DropReason, MavCodec, SequenceLoss
from .endpoint import Transport
from .px4 import mavlink2

_TLOG_STAMP = struct.Struct(">Q")
TLOG_BUFFER_BYTES = 1 << 16
POLL_S = 0.001  # how often a transport that select() cannot watch is read


@dataclass
class LinkCounters:
    received: int = 0
    sent: int = 0
    foreign: int = 0  # valid frames from another system id
    dropped_by: Counter = field(default_factory=Counter)  # DropReason -> frames
    sequence: SequenceLoss = field(default_factory=SequenceLoss)  # the vehicle's frames lost on the way

    @property
    def dropped(self) -> int:
        return sum(self.dropped_by.values())

    @property
    def bad_signature(self) -> int:
        return self.dropped_by[DropReason.BAD_SIGNATURE] + self.dropped_by[DropReason.REPLAYED]

    def as_dict(self) -> dict[str, int]:
        return {"received": self.received, "sent": self.sent, "foreign": self.foreign,
                "downlink_loss": self.sequence.loss, **{r.value: self.dropped_by[r] for r in DropReason}}


class TlogWriter:
    """Frames with their wall-clock receive/send time, as MAVProxy writes .tlog files."""

    def __init__(self, path: Path, wall: Callable[[], float] = time.time) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] | None = path.open("ab", buffering=TLOG_BUFFER_BYTES)
        self._wall = wall

    def write(self, frame: bytes) -> None:
        if self._file is not None:
            self._file.write(_TLOG_STAMP.pack(int(self._wall() * 1e6)) + frame)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


@dataclass
class MavlinkLink:
    transport: Transport
    codec: MavCodec
    target_system: int
    target_component: int = mavlink2.MAV_COMP_ID_AUTOPILOT1
    tlog: TlogWriter | None = None
    counters: LinkCounters = field(default_factory=LinkCounters)

    def fileno(self) -> int:
        return self.transport.fileno()

    @property
    def mav(self) -> "mavlink2.MAVLink":
        """To build messages: link.mav.heartbeat_encode(type=...)."""
        return self.codec.mav

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        frame = self.codec.encode(msg)
        self.transport.send(frame)
        self.counters.sent += 1
        if self.tlog is not None:
            self.tlog.write(frame)

    def poll(self) -> list["mavlink2.MAVLink_message"]:
        out: list[mavlink2.MAVLink_message] = []
        for data, source in self.transport.recv():
            decoded = self.codec.decode(data)
            self.counters.dropped_by.update(decoded.dropped)
            valid = False
            for msg in decoded.messages:
                if msg.get_srcSystem() != self.target_system:
                    self.counters.foreign += 1
                    continue
                self.counters.received += 1
                self.counters.sequence.see(msg)
                if self.tlog is not None:
                    self.tlog.write(bytes(msg.get_msgbuf()))
                out.append(msg)
                valid = True
            if valid:  # only a valid frame from our vehicle may move where we send
                self.transport.reply_to(source)
        return out

    def wait(self, timeout_s: float) -> bool:
        """Block until input is waiting or the timeout passes (the loop's only sleep)."""
        try:
            ready, _, _ = select.select([self.transport], [], [], max(0.0, timeout_s))
        except (OSError, ValueError, io.UnsupportedOperation):  # not selectable (a serial port on Windows): poll
            time.sleep(min(max(0.0, timeout_s), POLL_S))
            return True
        return bool(ready)

    def close(self) -> None:
        self.transport.close()
        if self.tlog is not None:
            self.tlog.close()

    def __enter__(self) -> "MavlinkLink":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
