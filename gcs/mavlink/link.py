"""The agent's MAVLink endpoint: a transport, the shared sans-IO codec, and a non-blocking reader.

`poll()` drains everything waiting and returns the decoded messages from the target system; dropped
frames are counted by reason, frames from other systems are counted and ignored. The vehicle's source is
locked at its first valid HEARTBEAT (a udpout link's is its configured remote from the start): frames from
any other address are counted and ignored, so a spoofer can neither feed the controller nor redirect its
setpoints. A locked source silent for `RELOCK_AFTER_S` may be replaced (a companion computer restarted). Every frame in and
out can be recorded to a standard .tlog (8-byte big-endian microseconds, then the frame), readable
by pymavlink's mavlogdump.py and MAVExplorer.
"""
from __future__ import annotations

import io
import logging
import select
import struct
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Callable, Mapping

from .codec import DropReason, MavCodec, SequenceLoss
from .endpoint import Transport
from .fixed_frames import plain_frame_id
from .px4 import mavlink2

log = logging.getLogger(__name__)
_TLOG_STAMP = struct.Struct(">Q")
TLOG_BUFFER_BYTES = 1 << 16
RELOCK_AFTER_S = 3.0
FOREIGN_SYSTEMS_KEPT = 8  # the other system ids a link names when it waits for its own in vain
POLL_S = 0.001  # how often a transport that select() cannot watch is read


@dataclass
class LinkCounters:
    received: int = 0
    sent: int = 0
    foreign: int = 0  # valid frames from another system id
    foreign_systems: set[int] = field(default_factory=set)  # which ones (the first few)
    foreign_source: int = 0  # valid frames from another address than the locked vehicle's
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
                "foreign_source": self.foreign_source,
                "downlink_loss": self.sequence.loss, **{r.value: self.dropped_by[r] for r in DropReason}}


class TlogWriter:
    """Frames with their wall-clock receive/send time, as MAVProxy writes .tlog files."""

    FLUSH_S = 0.1  # flushed at least this often: a killed agent loses at most this much of its link's record

    def __init__(self, path: Path, wall: Callable[[], float] = time.time) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] | None = path.open("ab", buffering=TLOG_BUFFER_BYTES)
        self._wall = wall
        self._flushed = wall()
        self.problem: str | None = None  # why the record stopped (a full disk): the link goes on

    def write(self, frame: bytes) -> None:
        if self._file is None:
            return
        now = self._wall()
        try:
            self._file.write(_TLOG_STAMP.pack(int(now * 1e6)) + frame)
            if now - self._flushed >= self.FLUSH_S:
                self._flushed = now
                self._file.flush()
        except OSError as exc:
            self.problem = f"tlog stopped: {exc.strerror or exc}"
            file, self._file = self._file, None
            try:
                file.close()
            except OSError:
                pass

    def close(self) -> None:
        if self._file is not None:
            try:
                self._file.close()
            except OSError as exc:
                self.problem = f"tlog stopped: {exc.strerror or exc}"
            self._file = None


@dataclass
class MavlinkLink:
    transport: Transport
    codec: MavCodec
    target_system: int
    target_component: int = mavlink2.MAV_COMP_ID_AUTOPILOT1
    tlog: TlogWriter | None = None
    counters: LinkCounters = field(default_factory=LinkCounters)
    clock: Callable[[], float] = time.monotonic

    def __post_init__(self) -> None:
        self.source: object | None = getattr(self.transport, "expected_source", None)  # locked vehicle address
        self._source_seen = -float("inf")

    def fileno(self) -> int:
        return self.transport.fileno()

    @property
    def mav(self) -> "mavlink2.MAVLink":
        """To build messages: link.mav.heartbeat_encode(type=...)."""
        return self.codec.mav

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        self.send_frame(self.codec.encode(msg))

    def send_frame(self, frame: bytes) -> None:
        """A frame of this link's codec (its next sequence number: `MavCodec.next_seq`), sent and recorded."""
        self.transport.send(frame)
        self.counters.sent += 1
        if self.tlog is not None:
            self.tlog.write(frame)

    def _from_vehicle(self, system: int, component: int, msg_id: int, source: object, now: float) -> bool:
        if system != self.target_system:
            self.counters.foreign += 1
            if len(self.counters.foreign_systems) < FOREIGN_SYSTEMS_KEPT:
                self.counters.foreign_systems.add(system)
            return False
        if source is None or source == self.source:
            self._source_seen = now
            return True
        heartbeat = msg_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT and component == self.target_component
        if heartbeat and (self.source is None or now - self._source_seen > RELOCK_AFTER_S):
            if self.source is not None:
                log.warning("vehicle %d now speaks from %s (was %s, silent for %.1f s)", self.target_system, source,
                            self.source, now - self._source_seen)
            self.source, self._source_seen = source, now
            return True
        self.counters.foreign_source += 1
        return False

    def poll(self) -> list["mavlink2.MAVLink_message"]:
        """Every message waiting from our vehicle."""
        return self.drain({})[0]

    def drain(self, plain: Mapping[int, int]) -> tuple[list["mavlink2.MAVLink_message"], dict[int, list[bytes]]]:
        """Everything waiting: the messages from our vehicle, and apart, by message id, the datagrams that are one
        plain frame (`fixed_frames.plain_frame_id`) of a `plain` id ({id: CRC extra}), checked and counted as
        messages are, for the caller to unpack (a link that verifies signatures, or a byte stream, puts none apart)."""
        now = self.clock()
        msgs: list[mavlink2.MAVLink_message] = []
        frames: dict[int, list[bytes]] = {}
        apart = plain if self.codec.signing is None and not self.codec.stream else {}
        for data, source in self.transport.recv():
            msg_id = plain_frame_id(data, apart) if apart else None
            if msg_id is None:
                msgs.extend(self.accept(data, source, now))
            elif self.accept_frame(data, msg_id, source, now):
                frames.setdefault(msg_id, []).append(data)
        return msgs, frames

    def accept(self, data: bytes, source: object, now: float) -> list["mavlink2.MAVLink_message"]:
        """What one datagram (or a stream's chunk) holds from our vehicle; everything else counted and dropped."""
        decoded = self.codec.decode(data)
        if decoded.dropped:
            self.counters.dropped_by.update(decoded.dropped)
        out = []
        for msg in decoded.messages:
            if not self._from_vehicle(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_msgId(), source, now):
                continue
            self.counters.received += 1
            self.counters.sequence.see(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
            if self.tlog is not None:
                self.tlog.write(bytes(msg.get_msgbuf()))
            out.append(msg)
        if out:  # only a valid frame from our vehicle may move where we send
            self.transport.reply_to(source)
        return out

    def accept_frame(self, frame: bytes, msg_id: int, source: object, now: float) -> bool:
        """A datagram that is one whole, unsigned MAVLink 2 frame whose CRC the caller has checked and whose payload
        it unpacks itself (`fixed_frames.plain_frame_id`): counted, recorded and held to the vehicle's system and
        address as `accept` holds a message; True if it is our vehicle's."""
        system, component = frame[5], frame[6]
        if not self._from_vehicle(system, component, msg_id, source, now):
            return False
        self.counters.received += 1
        self.counters.sequence.see(system, component, frame[4])
        if self.tlog is not None:
            self.tlog.write(frame)
        self.transport.reply_to(source)
        return True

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
