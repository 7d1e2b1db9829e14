"""The sans-IO MAVLink 2 codec of both edges (the agent's link and the vehicle's server): bytes in,
messages and counts out; messages in, bytes out. No sockets, no clocks, no files.

`decode(data)` splits frames itself (a datagram carries whole frames: a partial one is dropped, never
spliced onto the next datagram; a byte stream keeps its tail for the next call), then for each frame:
  1. length, incompat flags, message id known (`mavlink_map`), CRC with the message's CRC extra;
  2. with signing in force: the signature verified first, then the replay guard (so a forged frame
     can never move the replay state: pymavlink records a stream's timestamp before it checks the
     signature); unsigned frames pass only for `UNSIGNED_ALLOWED` ids;
  3. the payload unpacked into pymavlink's message object (`unpack.py`: what pymavlink's decoder does
     after its own checks, which here are done once).
Each dropped frame is counted under one reason (`DropReason`). `encode(msg)` packs (and signs) with an
increasing sequence number, which receivers use to compute loss (`pack.py`: pymavlink's bytes, without its
per-frame objects).
"""
from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass, field
from enum import Enum
from types import MappingProxyType
from typing import Mapping, NamedTuple

from .pack import Signer, crc16, frame
from .px4 import mavlink2
from .signing import UNSIGNED_ALLOWED, Signing, signature
from .unpack import unpack

V1_MARKER = mavlink2.PROTOCOL_MARKER_V1
V2_MARKER = mavlink2.PROTOCOL_MARKER_V2
V1_HEADER_LEN = mavlink2.HEADER_LEN_V1
V2_HEADER_LEN = mavlink2.HEADER_LEN_V2
CRC_LEN = 2
SIGNED = mavlink2.MAVLINK_IFLAG_SIGNED
SIGNATURE_BLOCK_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN  # link_id (1) + timestamp (6) + signature (6)
MAX_FRAME_LEN = V2_HEADER_LEN + 255 + CRC_LEN + SIGNATURE_BLOCK_LEN
MAX_DATAGRAM_LEN = 16 * MAX_FRAME_LEN  # larger datagrams are not MAVLink: dropped unparsed
_STAMP = struct.Struct("<IH")


class DropReason(Enum):
    BAD_DATA = "bad_data"  # bytes that are no frame, bad flags, a payload that does not unpack
    TRUNCATED = "truncated"  # a datagram ending inside a frame
    OVERSIZED = "oversized"  # a datagram far larger than any frame sequence
    BAD_CRC = "bad_crc"
    UNKNOWN_MESSAGE = "unknown_msg"
    BAD_SIGNATURE = "bad_signature"  # signed with another key, or not at all where signing is required
    REPLAYED = "replayed"  # a correctly signed frame with an old timestamp


class Decoded(NamedTuple):
    messages: list
    dropped: Mapping[DropReason, int]  # frames dropped, by reason (read-only)


NO_DROPS: Mapping[DropReason, int] = MappingProxyType({})


def _msg_id(frame: bytes | bytearray, v2: bool) -> int:
    return frame[7] | (frame[8] << 8) | (frame[9] << 16) if v2 else frame[5]


def _source(frame: bytes | bytearray, v2: bool) -> tuple[int, int]:
    return (frame[5], frame[6]) if v2 else (frame[3], frame[4])


class MavCodec:
    """One MAVLink endpoint's codec. `mav` builds messages (`codec.mav.heartbeat_encode(type=...)`);
    `encode` turns them into bytes; `decode` turns bytes into messages."""

    def __init__(self, system_id: int, component_id: int, *, stream: bool = False, signing: Signing | None = None) -> None:
        self.mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)  # builds messages, holds our seq
        self.stream = stream
        self._pending = b""
        self.signing: Signing | None = None
        self.set_signing(signing)

    @property
    def system_id(self) -> int:
        return self.mav.srcSystem

    def set_signing(self, signing: Signing | None) -> None:
        """Sign every outgoing frame and verify incoming ones (None: signing off, everything accepted)."""
        self.signing = signing  # `encode` signs with it (pack.py), stamped from its replay guard

    # -- out ---------------------------------------------------------------------------------------
    def encode(self, msg: "mavlink2.MAVLink_message") -> bytes:
        """The frame of `msg`, with the next sequence number (and signed, if signing is in force)."""
        mav = self.mav
        signer = None
        if self.signing is not None:
            guard = self.signing.guard  # its stamp is past our clock, every stamp sent and every one accepted
            signer = Signer(self.signing.key, self.signing.link_id, guard.timestamp)
            guard.timestamp += 1
        return frame(msg, self.next_seq(), mav.srcSystem, mav.srcComponent, signer)

    def next_seq(self) -> int:
        """The sequence number of the next frame sent (taken: the one after it is next), for `encode` and for frames
        packed elsewhere (`fixed_frames`)."""
        mav = self.mav
        seq = mav.seq
        mav.seq = (seq + 1) % 256
        return seq

    # -- in ----------------------------------------------------------------------------------------
    def decode(self, data: bytes) -> Decoded:
        drops: list[DropReason] = []  # counted at the end (most datagrams drop nothing)
        if not self.stream and len(data) > MAX_DATAGRAM_LEN:
            return Decoded([], MappingProxyType(Counter({DropReason.OVERSIZED: 1})))
        buf = self._pending + data if self.stream else data
        messages = []
        i, n = 0, len(buf)
        in_junk = False
        while i < n:
            marker = buf[i]
            if marker != V2_MARKER and marker != V1_MARKER:
                if not in_junk:
                    drops.append(DropReason.BAD_DATA)
                    in_junk = True
                i += 1
                continue
            in_junk = False
            v2 = marker == V2_MARKER
            header = V2_HEADER_LEN if v2 else V1_HEADER_LEN
            if n - i < header:
                break
            flags = buf[i + 2] if v2 else 0
            total = header + buf[i + 1] + CRC_LEN + (SIGNATURE_BLOCK_LEN if flags & SIGNED else 0)
            if n - i < total:
                break
            frame = buf[i:i + total]
            msg, reason = self._frame(frame, v2, flags)
            if msg is not None:
                messages.append(msg)
                i += total
            else:
                drops.append(reason)
                # a datagram's frames are whole: skip this one; a stream resynchronises byte by byte
                i += 1 if self.stream else total
        if self.stream:
            self._pending = buf[i:][-MAX_FRAME_LEN:]
        elif i < n:
            drops.append(DropReason.TRUNCATED)
        return Decoded(messages, MappingProxyType(Counter(drops)) if drops else NO_DROPS)

    def _frame(self, frame: bytes, v2: bool, flags: int) -> tuple[object | None, DropReason | None]:
        if flags & ~SIGNED:
            return None, DropReason.BAD_DATA
        msg_id = _msg_id(frame, v2)
        msg_type = mavlink2.mavlink_map.get(msg_id)
        if msg_type is None:
            return None, DropReason.UNKNOWN_MESSAGE
        signed = bool(flags & SIGNED)
        body_end = len(frame) - (SIGNATURE_BLOCK_LEN if signed else 0)
        if crc16(frame[1:body_end - CRC_LEN], msg_type.crc_extra) != frame[body_end - 2] | (frame[body_end - 1] << 8):
            return None, DropReason.BAD_CRC
        if self.signing is not None:
            reason = self._check_signature(frame, v2, signed, msg_id)
            if reason is not None:
                return None, reason
        try:
            msg = unpack(frame, v2, signed, msg_type)
        except (struct.error, TypeError, ValueError, mavlink2.MAVError):
            return None, DropReason.BAD_DATA
        msg._signed = signed
        return msg, None

    def _check_signature(self, frame: bytes, v2: bool, signed: bool, msg_id: int) -> DropReason | None:
        assert self.signing is not None
        if not signed:
            return DropReason.BAD_SIGNATURE if self.signing.enforce and msg_id not in UNSIGNED_ALLOWED else None
        if signature(self.signing.key, frame[:-6]) != frame[-6:]:
            return DropReason.BAD_SIGNATURE
        low, high = _STAMP.unpack(frame[-12:-6])
        link_id = frame[-13]
        if not self.signing.guard.accept((link_id, *_source(frame, v2)), low | (high << 32)):
            return DropReason.REPLAYED
        return None


@dataclass
class SequenceLoss:
    """Loss on one link from the senders' sequence numbers (MAVLink's seq, per system and component).
    A gap of d (1..128) means d - 1 frames lost; a repeat or an older frame (reordered) is not counted."""

    last: dict[tuple[int, int], int] = field(default_factory=dict)
    expected: int = 0
    received: int = 0

    def see(self, system: int, component: int, seq: int) -> None:
        """A frame of this sender (system, component) with this sequence number has arrived."""
        source = (system, component)
        last = self.last.get(source)
        gap = 1 if last is None else (seq - last) % 256
        if 0 < gap <= 128:
            self.last[source] = seq
            self.expected += gap
            self.received += 1

    @property
    def loss(self) -> float:
        return 1.0 - self.received / self.expected if self.expected else 0.0
