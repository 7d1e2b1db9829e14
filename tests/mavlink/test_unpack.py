"""The codec's payload unpacking builds what pymavlink's decoder builds, for every message of the dialect."""
from __future__ import annotations

import random

import pytest

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.unpack import unpack

TYPES = sorted(mavlink2.mavlink_map.items())


def _frame(msg_id: int, msg_type: type, payload: bytes, v2: bool, seq: int) -> bytes:
    if v2:
        header = bytes([mavlink2.PROTOCOL_MARKER_V2, len(payload), 0, 0, seq, 7, 1,
                        msg_id & 0xFF, (msg_id >> 8) & 0xFF, msg_id >> 16])
    else:
        header = bytes([mavlink2.PROTOCOL_MARKER_V1, len(payload), seq, 7, 1, msg_id])
    crc = mavlink2.x25crc(header[1:] + payload)
    crc.accumulate(bytes([msg_type.crc_extra]))
    return header + payload + bytes([crc.crc & 0xFF, crc.crc >> 8])


def _same(a, b) -> None:
    assert type(a) is type(b)
    assert repr([getattr(a, f) for f in a.fieldnames]) == repr([getattr(b, f) for f in b.fieldnames])
    assert (a.get_header().__dict__, a.get_msgbuf(), a.get_payload(), a.get_crc()) == \
        (b.get_header().__dict__, b.get_msgbuf(), b.get_payload(), b.get_crc())


@pytest.mark.parametrize("msg_id, msg_type", TYPES, ids=[t.msgname for _, t in TYPES])
def test_every_message_unpacks_as_pymavlink_decodes_it(msg_id, msg_type):
    rng = random.Random(msg_id)
    parser = mavlink2.MAVLink(None)
    size = msg_type.unpacker.size
    for k in range(6):
        payload = bytes(rng.randrange(256) for _ in range(size))
        if k % 2:  # MAVLink 2 trims trailing zeros; strings end in zeros
            payload = payload[: rng.randrange(1, size + 1)]
        v2 = k < 4 or msg_id > 255
        if not v2 and len(payload) < size:
            payload += bytes(size - len(payload))
        frame = _frame(msg_id, msg_type, payload, v2, k)
        _same(unpack(frame, v2, False, msg_type), parser.decode(bytearray(frame)))


def test_the_codec_still_decodes_what_it_encodes():
    a, b = MavCodec(1, 1), MavCodec(255, 190)
    msg = a.mav.set_attitude_target_encode(time_boot_ms=5, target_system=1, target_component=1, type_mask=7,
                                           q=[1.0, 0.0, 0.0, 0.0], body_roll_rate=0.0, body_pitch_rate=0.0,
                                           body_yaw_rate=0.0, thrust=0.5)
    (out,) = b.decode(a.encode(msg)).messages
    assert out.q == [1.0, 0.0, 0.0, 0.0] and out.thrust == 0.5 and out.get_srcSystem() == 1
