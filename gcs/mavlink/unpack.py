"""A checked frame's payload to pymavlink's message object, without pymavlink's second pass over the frame.

`MavCodec` has already split the frame, checked its length, message id, CRC and signature (in that order,
see codec.py); pymavlink's own `decode` would check the CRC and the signing state again and rebuild its
tables per call. This does only the rest, as pymavlink does it: zero-pad a trimmed MAVLink 2 payload, unpack
it, put the fields back in declaration order (arrays as lists), strip strings, and build the same message
object (the same class, fields, header, buffer and CRC: tests/mavlink/test_unpack.py compares the two on
every message of the dialect).
"""
from __future__ import annotations

from functools import lru_cache
from typing import Callable, NamedTuple

from .px4 import mavlink2

CRC_LEN = 2
HEADER_LEN_V1, HEADER_LEN_V2 = mavlink2.HEADER_LEN_V1, mavlink2.HEADER_LEN_V2
SIGNATURE_BLOCK_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN


class _Layout(NamedTuple):
    fields: Callable[[tuple], list]  # the unpacked wire tuple to the constructor's arguments
    strings: tuple[int, ...]  # which of those are strings (stripped of their zero padding)
    size: int  # the payload's full length


@lru_cache(maxsize=None)
def _fields(msg_type: type) -> Callable[[tuple], list]:
    """How to turn the unpacked wire tuple of `msg_type` into its constructor's arguments."""
    orders, lengths = msg_type.orders, msg_type.lengths
    if sum(lengths) == len(lengths):  # no arrays: a permutation
        return lambda t: [t[o] for o in orders]
    spans = [(sum(lengths[:o]), lengths[o]) for o in orders]

    def with_arrays(t: tuple) -> list:
        out: list = []
        for tip, n in spans:
            f = t[tip]
            out.append(f if n == 1 or isinstance(f, bytes) else list(t[tip:tip + n]))
        return out
    return with_arrays


_LAYOUTS: dict[type, _Layout] = {}  # a plain dict: read for every frame (lru_cache's call costs more)


def string_fields(msg_type: type) -> frozenset[str]:
    """The fields of `msg_type` that are char arrays: strings on the wire, zero-padded."""
    declared = dict(zip(msg_type.fieldnames, msg_type.fieldtypes))
    return frozenset(name for name, n in zip(msg_type.ordered_fieldnames, msg_type.array_lengths)
                     if declared[name] == "char" and n > 0)


def _layout(msg_type: type) -> _Layout:
    layout = _LAYOUTS.get(msg_type)
    if layout is None:
        names = string_fields(msg_type)
        strings = tuple(i for i, name in enumerate(msg_type.fieldnames) if name in names)
        layout = _LAYOUTS[msg_type] = _Layout(_fields(msg_type), strings, msg_type.unpacker.size)
    return layout


def unpack(frame: bytes, v2: bool, signed: bool, msg_type: type) -> "mavlink2.MAVLink_message":
    """The message of a frame whose length, CRC and signature are already checked. Raises struct.error or
    TypeError (a payload that does not unpack into the message) like pymavlink's decoder does."""
    end = len(frame) - CRC_LEN - (SIGNATURE_BLOCK_LEN if signed else 0)
    layout = _layout(msg_type)
    payload = frame[HEADER_LEN_V2 if v2 else HEADER_LEN_V1:end]
    if len(payload) < layout.size:  # MAVLink 2 trims trailing zeros
        payload = payload + bytes(layout.size - len(payload))
    fields = layout.fields(msg_type.unpacker.unpack(payload[:layout.size]))
    for i in layout.strings:
        fields[i] = fields[i].rstrip(b"\x00")
    m = msg_type(*fields)
    h = m._header  # the constructor's, filled in from the frame
    if v2:
        h.incompat_flags, h.compat_flags = frame[2], frame[3]
        h.seq, h.srcSystem, h.srcComponent = frame[4], frame[5], frame[6]
    else:
        h.seq, h.srcSystem, h.srcComponent = frame[2], frame[3], frame[4]
    h.mlen = frame[1]
    buf = bytearray(frame)
    m._signed = False  # as pymavlink reports it without a key: the codec sets its own verdict
    m._msgbuf = buf
    m._payload = buf[6:end]
    m._crc = frame[end] | (frame[end + 1] << 8)
    return m
