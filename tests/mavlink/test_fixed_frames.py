"""Frames of one fixed-layout message for many senders at once are the bytes pymavlink packs, frame by frame, for
every message of the dialect without a string field (random payloads, trailing zeros trimmed, each sender's own
ids and sequence number)."""
from __future__ import annotations

import random

import numpy as np
import pytest

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.fixed_frames import FixedFrames, NotFixedLayout, wire_dtype
from gcs.mavlink.px4 import mavlink2

TYPES = sorted(mavlink2.mavlink_map.items())
FIXED = [(i, t) for i, t in TYPES if not any(ft == "char" for ft in t.fieldtypes)]


def _rows(frames: FixedFrames, rng: random.Random, n: int) -> np.ndarray:
    """Random payload bytes as rows (some with trailing zeros, one all zero), read back in the wire types."""
    size = frames.dtype.itemsize
    raw = bytearray(rng.randrange(256) for _ in range(n * size))
    for i in range(0, n, 2):  # trailing zeros, which MAVLink 2 trims (at least one byte stays)
        cut = rng.randrange(0, size)
        raw[i * size + cut:(i + 1) * size] = bytes(size - cut)
    rows = np.frombuffer(bytes(raw), dtype=frames.dtype).copy()
    for name in rows.dtype.names:  # random bits make NaNs, whose payload pymavlink's Python floats do not keep
        col = rows[name]
        if col.dtype.kind == "f":
            col[~np.isfinite(col)] = 0.5
    return rows


def _pymavlink(msg_type: type, row: np.void, seq: int, system_id: int, component_id: int) -> bytes:
    """pymavlink's frame of the same field values."""
    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    mav.seq = seq
    values = {name: (row[name].tolist() if np.ndim(row[name]) else row[name].item()) for name in row.dtype.names}
    return bytes(msg_type(*(values[name] for name in msg_type.fieldnames)).pack(mav))


@pytest.mark.parametrize("msg_id, msg_type", FIXED, ids=[t.__name__[8:-8] for _, t in FIXED])
def test_every_fixed_layout_message_packs_as_pymavlink_packs_it(msg_id, msg_type) -> None:
    frames = FixedFrames(msg_type)
    rng = random.Random(msg_id)
    n = 7
    rows = _rows(frames, rng, n)
    seqs, systems, components = [rng.randrange(256) for _ in range(n)], list(range(1, n + 1)), [1] * n
    got = frames.frames(rows, seqs, systems, components)
    for i in range(n):
        assert got[i] == _pymavlink(msg_type, rows[i], seqs[i], systems[i], components[i]), (msg_type.__name__, i)


def test_the_telemetry_streams_are_fixed_layout_and_strings_are_refused() -> None:
    for msg_type in (mavlink2.MAVLink_local_position_ned_message, mavlink2.MAVLink_attitude_quaternion_message):
        assert wire_dtype(msg_type).itemsize == msg_type.unpacker.size
    assert wire_dtype(mavlink2.MAVLink_attitude_quaternion_message)["repr_offset_q"].shape == (4,)
    with pytest.raises(NotFixedLayout, match="STATUSTEXT|statustext"):
        FixedFrames(mavlink2.MAVLink_statustext_message)
    assert len(FIXED) > 100  # the dialect's numeric messages, not a handful


def test_a_frame_decodes_with_its_sender_and_sequence_number() -> None:
    frames = FixedFrames(mavlink2.MAVLink_local_position_ned_message)
    rows = frames.payloads(2)
    rows["time_boot_ms"], rows["x"], rows["vz"] = [10, 20], [1.5, -2.25], [0.0, 3.0]
    a, b = frames.frames(rows, [254, 9], [3, 4], [1, 1])
    m = MavCodec(255, 190).decode(a + b).messages
    assert [(x.get_srcSystem(), x.get_seq(), x.time_boot_ms, x.x, x.vz) for x in m] == [(3, 254, 10, 1.5, 0.0),
                                                                                       (4, 9, 20, -2.25, 3.0)]
