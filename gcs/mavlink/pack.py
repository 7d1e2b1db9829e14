"""A message object to its MAVLink 2 frame, without pymavlink's per-frame objects.

pymavlink's `msg.pack(mav)` builds a header object, a bytearray grown four times, two CRC objects and a
struct per frame, and stores them all on the message. Every vehicle sends ~150 frames a second and an agent
host sends one setpoint per agent per tick, so this packs the same bytes directly: the payload with the
message's own struct (fields in wire order, arrays spread, strings raw), trailing zeros trimmed (at least one
byte kept, as pymavlink does), header, CRC-16/MCRF4XX with the message's CRC extra, and the signature block
when signing is on. tests/mavlink/test_pack.py compares the bytes with pymavlink's on every message of the
dialect, signed and unsigned. The message object is left as it was built.
"""
from __future__ import annotations

import struct
from functools import lru_cache
from operator import attrgetter
from typing import Callable, NamedTuple

from .px4 import mavlink2
from .signing import signature
from .unpack import string_fields

_HEADER = struct.Struct("<BBBBBBBHB")  # marker, len, incompat, compat, seq, sysid, compid, msgid (24 bits)
_CRC = struct.Struct("<H")
_LINK_STAMP = struct.Struct("<BQ")  # link id, 48-bit timestamp (the first 7 bytes)
_MCRF4XX: Callable[[bytes, int], int] | None = getattr(mavlink2, "mcrf4xx", None)  # fastcrc's, as pymavlink uses
CRC_SEED = 0xFFFF


def crc16(data: bytes, crc_extra: int) -> int:
    """MAVLink's checksum of a frame's bytes after the marker, with the message's CRC extra."""
    if _MCRF4XX is not None:
        return _MCRF4XX(bytes((crc_extra,)), _MCRF4XX(data, CRC_SEED))
    crc = mavlink2.x25crc(data)
    crc.accumulate(bytes((crc_extra,)))
    return crc.crc


class Signer(NamedTuple):
    key: bytes
    link_id: int
    timestamp: int  # this frame's: the caller keeps them increasing


@lru_cache(maxsize=None)
def payload_of(msg_type: type) -> Callable[["mavlink2.MAVLink_message"], bytes]:
    """How `msg_type.pack` builds its payload: its struct over the fields in wire order, each array spread
    over its elements and each string as the raw bytes it was given."""
    strings = string_fields(msg_type)
    names, spread = [], []
    for name, n in zip(msg_type.ordered_fieldnames, msg_type.array_lengths):
        string = name in strings
        names.append(f"_{name}_raw" if string else name)
        spread.append(n if n > 0 and not string else 0)
    get, pack = attrgetter(*names), msg_type.unpacker.pack
    if len(names) == 1:
        if spread[0]:
            return lambda m: pack(*get(m)[:spread[0]])
        return lambda m: pack(get(m))
    if not any(spread):
        return lambda m: pack(*get(m))
    layout = tuple(enumerate(spread))

    def with_arrays(m: "mavlink2.MAVLink_message") -> bytes:
        values = get(m)
        flat: list = []
        for i, n in layout:
            if n:
                flat.extend(values[i][:n])
            else:
                flat.append(values[i])
        return pack(*flat)
    return with_arrays


def frame(msg: "mavlink2.MAVLink_message", seq: int, system_id: int, component_id: int,
          signer: Signer | None = None) -> bytes:
    """The MAVLink 2 frame of `msg`, byte for byte what `msg.pack(mav)` returns for a `mav` in this state.
    Raises struct.error for a field that does not fit its type, as pymavlink does (and for an array shorter
    than declared, where pymavlink raises IndexError)."""
    t = type(msg)
    payload = payload_of(t)(msg).rstrip(b"\x00") or b"\x00"
    msg_id = t.id
    flags = 0 if signer is None else mavlink2.MAVLINK_IFLAG_SIGNED
    head = _HEADER.pack(mavlink2.PROTOCOL_MARKER_V2, len(payload), flags, 0, seq, system_id, component_id,
                        msg_id & 0xFFFF, msg_id >> 16)
    body = head + payload
    out = body + _CRC.pack(crc16(body[1:], t.crc_extra))
    if signer is None:
        return out
    out += _LINK_STAMP.pack(signer.link_id, signer.timestamp)[:7]
    return out + signature(signer.key, out)
