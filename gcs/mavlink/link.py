"""One MAVLink 2 endpoint per vehicle: a transport, pymavlink's sans-IO codec, and a non-blocking reader.

`poll()` drains everything waiting and returns the parsed messages from the target system; malformed
or wrongly signed frames are dropped and counted, frames from other systems are counted and ignored.
Every frame in and out can be recorded to a standard .tlog (8-byte big-endian microseconds, then the
frame), readable by pymavlink's mavlogdump.py and MAVExplorer.
"""
from __future__ import annotations

import logging
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from .px4 import mavlink2, new_codec, reset_parser
from .signing import enable_signing
from .transport import Endpoint, Transport, open_transport

log = logging.getLogger(__name__)
_TLOG_STAMP = struct.Struct(">Q")
TLOG_BUFFER_BYTES = 1 << 16


@dataclass
class LinkCounters:
    received: int = 0
    sent: int = 0
    bad_data: int = 0  # malformed, bad CRC, unknown id
    bad_signature: int = 0  # unsigned or wrongly signed when signing is enforced
    foreign: int = 0  # from another system id

    @property
    def dropped(self) -> int:
        return self.bad_data + self.bad_signature


@dataclass
class MavlinkLink:
    endpoint: Endpoint
    system_id: int
    component_id: int
    target_system: int
    target_component: int = mavlink2.MAV_COMP_ID_AUTOPILOT1
    tlog_path: Path | None = None
    signing_key: bytes | None = None
    counters: LinkCounters = field(default_factory=LinkCounters)

    def __post_init__(self) -> None:
        self._codec = new_codec(self.system_id, self.component_id)
        if self.signing_key is not None:
            enable_signing(self._codec, self.signing_key, link_id=self.system_id, enforce=True)
        self._tlog: IO[bytes] | None = None
        if self.tlog_path is not None:
            self.tlog_path.parent.mkdir(parents=True, exist_ok=True)
            self._tlog = self.tlog_path.open("ab", buffering=TLOG_BUFFER_BYTES)
        try:
            self.transport: Transport = open_transport(self.endpoint)
        except Exception:
            if self._tlog is not None:
                self._tlog.close()
            raise

    def fileno(self) -> int:
        return self.transport.fileno()

    @property
    def mav(self) -> "mavlink2.MAVLink":
        """The codec, to build messages: link.mav.heartbeat_encode(...)."""
        return self._codec

    def _record(self, frame: bytes) -> None:
        if self._tlog is not None:
            self._tlog.write(_TLOG_STAMP.pack(int(time.time() * 1e6)) + frame)

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        frame = msg.pack(self._codec)
        self.transport.send(frame)
        self.counters.sent += 1
        self._record(frame)

    def poll(self) -> list["mavlink2.MAVLink_message"]:
        out: list[mavlink2.MAVLink_message] = []
        for data, source in self.transport.recv():
            try:
                msgs = self._codec.parse_buffer(data) or []
            except Exception:  # noqa: BLE001 - any parser failure is a malformed frame
                self.counters.bad_data += 1
                continue
            if self.transport.datagram and self._codec.buf_len() > 0:
                self.counters.bad_data += 1  # a truncated frame: never splice it onto the next datagram
                reset_parser(self._codec)
            valid = False
            for msg in msgs:
                if msg.get_type() == "BAD_DATA":
                    if "signature" in str(getattr(msg, "reason", "")).lower():
                        self.counters.bad_signature += 1
                    else:
                        self.counters.bad_data += 1
                    continue
                if msg.get_srcSystem() != self.target_system:
                    self.counters.foreign += 1
                    continue
                self.counters.received += 1
                self._record(bytes(msg.get_msgbuf()))
                out.append(msg)
                valid = True
            if valid:  # only a valid frame from our vehicle may move where we send
                self.transport.reply_to(source)
        return out

    def close(self) -> None:
        self.transport.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def __enter__(self) -> "MavlinkLink":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
