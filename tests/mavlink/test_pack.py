"""The codec packs the bytes pymavlink packs, for every message of the dialect, signed and unsigned."""
from __future__ import annotations

import random
import struct

import pytest

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.pack import Signer, crc16, frame
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.signing import ReplayGuard, Signing

TYPES = sorted(mavlink2.mavlink_map.items())
KEY = bytes(range(32))


def _messages(msg_id: int, msg_type: type) -> list:
    """Messages with random field values (strings, arrays and trimmed zeros included), as a receiver has them."""
    rng = random.Random(msg_id)
    sender, parser = mavlink2.MAVLink(None, srcSystem=7, srcComponent=1), mavlink2.MAVLink(None)
    size = msg_type.unpacker.size
    out = []
    for k in range(6):
        payload = bytearray(rng.randrange(256) for _ in range(size))
        if k % 2:  # trailing zeros: MAVLink 2 trims them, at least one byte stays
            cut = rng.randrange(0, size)
            payload[cut:] = bytes(size - cut)
        msg = msg_type(*_fields(msg_type, bytes(payload)))
        out.append(parser.decode(bytearray(msg.pack(sender))))
    return out


def _fields(msg_type: type, payload: bytes) -> list:
    t = msg_type.unpacker.unpack(payload)
    spans, at = [], 0
    for n in msg_type.lengths:
        spans.append((at, n))
        at += n
    fields = []
    for o in msg_type.orders:
        tip, n = spans[o]
        f = t[tip]
        fields.append(f if n == 1 or isinstance(f, bytes) else list(t[tip:tip + n]))
    return fields


@pytest.mark.parametrize("msg_id, msg_type", TYPES, ids=[t.msgname for _, t in TYPES])
def test_every_message_packs_as_pymavlink_packs_it(msg_id, msg_type):
    for k, msg in enumerate(_messages(msg_id, msg_type)):
        mav = mavlink2.MAVLink(None, srcSystem=200 + k, srcComponent=190)
        mav.seq = 250 + k
        assert frame(msg, mav.seq, 200 + k, 190) == msg.pack(mav)
        mav.signing.secret_key, mav.signing.sign_outgoing = KEY, True
        mav.signing.link_id, mav.signing.timestamp = 3, 123_456_789 + k
        assert frame(msg, mav.seq, 200 + k, 190, Signer(KEY, 3, 123_456_789 + k)) == msg.pack(mav)


def test_the_crc_is_mavlinks_with_and_without_the_c_implementation(monkeypatch):
    """CRC-16/MCRF4XX: its check value, and pymavlink's pure-Python CRC on a frame's bytes with a CRC extra."""
    assert crc16(b"12345678", ord("9")) == 0x6F91  # the standard check value of "123456789"
    data = bytes(range(40))
    ref = mavlink2._x25crc_slow(data)
    ref.accumulate(bytes((137,)))
    assert crc16(data, 137) == ref.crc
    monkeypatch.setattr("gcs.mavlink.pack._MCRF4XX", None)
    monkeypatch.setattr(mavlink2, "x25crc", mavlink2._x25crc_slow)
    assert crc16(data, 137) == ref.crc and crc16(b"12345678", ord("9")) == 0x6F91


def test_a_value_that_does_not_fit_its_field_raises_as_pymavlink_does():
    msg = mavlink2.MAVLink_heartbeat_message(2, 12, 300, 0, 4, 3)  # base_mode is a uint8
    with pytest.raises(struct.error):
        frame(msg, 0, 1, 1)


def test_signed_frames_carry_increasing_stamps_from_the_shared_guard_and_verify():
    guard = ReplayGuard(timestamp=1000)
    a = MavCodec(1, 1, signing=Signing(KEY, 2, guard))
    b = MavCodec(255, 190, signing=Signing(KEY, 0, ReplayGuard()))
    hb = a.mav.heartbeat_encode(2, 12, 0, 0, 4, 3)
    frames = [a.encode(hb) for _ in range(3)]
    stamps = [int.from_bytes(f[-12:-6], "little") for f in frames]
    assert stamps == [1000, 1001, 1002] and guard.timestamp == 1003
    assert [f[4] for f in frames] == [0, 1, 2]  # sequence numbers
    got = [m for f in frames for m in b.decode(f).messages]
    assert len(got) == 3 and all(m._signed for m in got)
    guard.timestamp = 5000  # a frame accepted from a faster clock moves our stamp on
    assert int.from_bytes(a.encode(hb)[-12:-6], "little") == 5000
