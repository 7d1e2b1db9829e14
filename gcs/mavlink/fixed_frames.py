"""MAVLink 2 frames of one fixed-layout message for many senders at once: packed (a vehicle host's telemetry of a
wake) and unpacked (an agent host's intake of a tick).

The payloads are one numpy structured array in the message's wire order (its struct format read field by field:
numbers and arrays of numbers, no strings), converted to the wire types in one pass and laid out with one
`tobytes`; each frame then gets its header, its payload with the trailing zeros trimmed (at least one byte kept,
as pymavlink does) and its CRC-16/MCRF4XX with the message's CRC extra. Unsigned only: a signed link encodes
frame by frame (`MavCodec.encode`). One datagram per frame stays the caller's (PX4 sends one per message).
Byte for byte what pymavlink's `msg.pack(mav)` gives: tests/mavlink/test_fixed_frames.py. The other way,
`plain_frame_id` recognises a datagram that is one whole, unsigned frame of a wanted message with a valid CRC (any
other datagram is left to `MavCodec.decode`, which counts what is wrong with it), and `rows` unpacks the payloads of
many such frames into one structured array, the trimmed zeros restored. Sans-IO.
"""
from __future__ import annotations

import re
import struct
from typing import Mapping, Sequence

import numpy as np

from .pack import crc16
from .px4 import mavlink2

_HEADER = struct.Struct("<BBBBBBBHB")  # marker, len, incompat, compat, seq, sysid, compid, msgid (24 bits)
_CRC = struct.Struct("<H")
_NUMPY_OF_STRUCT = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "Q": "<u8", "q": "<i8",
                    "f": "<f4", "d": "<f8"}
_TOKEN = re.compile(r"(\d*)([A-Za-z])")


HEADER_LEN, CRC_LEN = 10, 2


class NotFixedLayout(ValueError):
    """A message with a string field (its payload is not one row of numbers)."""


def wire_dtype(msg_type: type) -> np.dtype:
    """The message's payload as a numpy structured type: its fields in wire order, little-endian, unpadded."""
    fmt = msg_type.unpacker.format
    tokens = _TOKEN.findall(fmt.lstrip("<"))
    names, lengths = msg_type.ordered_fieldnames, msg_type.array_lengths
    if len(tokens) != len(names):
        raise NotFixedLayout(f"{msg_type.__name__}: {fmt} does not read as one value or array per field")
    fields = []
    for (count, code), name, n in zip(tokens, names, lengths):
        base = _NUMPY_OF_STRUCT.get(code)
        if base is None:
            raise NotFixedLayout(f"{msg_type.__name__}.{name}: struct code {code!r} is not a number")
        fields.append((name, base, (n,)) if n > 0 else (name, base))
    dtype = np.dtype(fields)
    assert dtype.itemsize == msg_type.unpacker.size, (msg_type.__name__, dtype.itemsize, msg_type.unpacker.size)
    return dtype


class FixedFrames:
    """The frames of one message type, for many senders at once (`frames`)."""

    def __init__(self, msg_type: type) -> None:
        self.msg_type = msg_type
        self.dtype = wire_dtype(msg_type)
        self._id = msg_type.id
        self._crc_extra = msg_type.crc_extra

    def payloads(self, n: int) -> np.ndarray:
        """(n,) rows to fill, field by field (`rows["x"] = ...`), in the wire types."""
        return np.zeros(n, dtype=self.dtype)

    def rows(self, frames: Sequence[bytes]) -> np.ndarray:
        """The payloads of these frames (each a whole unsigned frame of this message) as (n,) rows."""
        size = self.dtype.itemsize
        raw = b"".join(f[HEADER_LEN:-CRC_LEN].ljust(size, b"\x00")[:size] for f in frames)
        return np.frombuffer(raw, dtype=self.dtype)

    def frames(self, rows: np.ndarray, seq: Sequence[int], system_id: Sequence[int], component_id: Sequence[int]
               ) -> list[bytes]:
        """Row i as the frame of sender (system_id[i], component_id[i]) with sequence number seq[i]."""
        size, msg_id, extra = self.dtype.itemsize, self._id, self._crc_extra
        buf = rows.tobytes()
        out = []
        for i in range(len(rows)):
            payload = buf[i * size:(i + 1) * size].rstrip(b"\x00") or b"\x00"
            body = _HEADER.pack(mavlink2.PROTOCOL_MARKER_V2, len(payload), 0, 0, seq[i], system_id[i],
                                component_id[i], msg_id & 0xFFFF, msg_id >> 16) + payload
            out.append(body + _CRC.pack(crc16(body[1:], extra)))
        return out


def plain_frame_id(data: bytes, crc_extras: Mapping[int, int]) -> int | None:
    """The message id of a datagram that is exactly one unsigned MAVLink 2 frame of one of `crc_extras`' ids
    ({id: CRC extra}) with a valid CRC; None for anything else."""
    n = len(data)
    if n < HEADER_LEN + CRC_LEN or data[0] != mavlink2.PROTOCOL_MARKER_V2 or data[2] != 0:  # not v2, or signed
        return None
    if n != HEADER_LEN + data[1] + CRC_LEN:  # more than one frame, or a cut one
        return None
    msg_id = data[7] | data[8] << 8 | data[9] << 16
    extra = crc_extras.get(msg_id)
    if extra is None or crc16(data[1:-CRC_LEN], extra) != data[-2] | data[-1] << 8:
        return None
    return msg_id
