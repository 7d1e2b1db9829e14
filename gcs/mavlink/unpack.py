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
from typing import Callable

from .px4 import mavlink2

CRC_LEN = 2
SIGNATURE_BLOCK_LEN = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN


@lru_cache(maxsize=None)
def _layout(msg_type: type) -> Callable[[tuple], list]:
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


def unpack(frame: bytes, v2: bool, signed: bool, msg_type: type) -> "mavlink2.MAVLink_message":
    """The message of a frame whose length, CRC and signature are already checked. Raises struct.error or
    TypeError (a payload that does not unpack into the message) like pymavlink's decoder does."""
    header_len = mavlink2.HEADER_LEN_V2 if v2 else mavlink2.HEADER_LEN_V1
    end = len(frame) - CRC_LEN - (SIGNATURE_BLOCK_LEN if signed else 0)
    unpacker = msg_type.unpacker
    payload = frame[header_len:end]
    if len(payload) < unpacker.size:  # MAVLink 2 trims trailing zeros
        payload = payload + bytes(unpacker.size - len(payload))
    fields = _layout(msg_type)(unpacker.unpack(payload[:unpacker.size]))
    for i, f in enumerate(fields):
        if isinstance(f, bytes):
            fields[i] = f.rstrip(b"\x00")
    m = msg_type(*fields)
    if v2:
        incompat, compat, seq, src_system, src_component = frame[2], frame[3], frame[4], frame[5], frame[6]
        msg_id = frame[7] | (frame[8] << 8) | (frame[9] << 16)
    else:
        incompat, compat, seq, src_system, src_component, msg_id = 0, 0, frame[2], frame[3], frame[4], frame[5]
    buf = bytearray(frame)
    m._signed = False  # as pymavlink reports it without a key: the codec sets its own verdict
    m._msgbuf = buf
    m._payload = buf[6:end]
    m._crc = frame[end] | (frame[end + 1] << 8)
    m._header = mavlink2.MAVLink_header(msg_id, incompat, compat, frame[1], seq, src_system, src_component)
    return m
