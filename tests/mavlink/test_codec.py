"""The sans-IO codec of both MAVLink edges: golden bytes in and out, drop reasons, streams, signing."""
from __future__ import annotations

import hashlib

import pytest

from gcs.mavlink.codec import MAX_DATAGRAM_LEN, DropReason, MavCodec
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, mavlink2
from gcs.mavlink.signing import KEY_LEN, ReplayGuard, Signing, key_from_text

# Recorded once from the codec and checked below against pymavlink's own parser as well.
HEARTBEAT_HOLD_ARMED = bytes.fromhex("fd09000000010100000000000403020c9d04034666")  # sys 1, seq 0
SET_ATTITUDE_TARGET_YAW90 = bytes.fromhex(
    "fd27000007f5be52000040e20100f304353f0000000000000000f304353f0000000000000000000000000000003f0101078d1b")
COMMAND_LONG_OFFBOARD = bytes.fromhex(
    "fd20000008f5be4c0000000001430000c0400000000000000000000000000000000000000000b0000101e244")
GOLDEN_KEY = hashlib.sha256(b"golden").digest()
GOLDEN_STAMP = 0x123456789A
SIGNED_ARM = bytes.fromhex(
    "fd20010000f5be4c00000000803f00000000000000000000000000000000000000000000000090010101ddf3039a7856341200ab11f72cd4e5")


def _signing(link_id: int = 3, stamp: int = GOLDEN_STAMP, guard: ReplayGuard | None = None) -> Signing:
    return Signing(GOLDEN_KEY, link_id, guard or ReplayGuard(timestamp=stamp))


def _ground() -> MavCodec:
    g = MavCodec(245, 190)
    g.mav.seq = 7
    return g


def test_encode_gives_the_golden_bytes_and_increasing_sequence_numbers():
    v = MavCodec(1, 1)
    hb = v.mav.heartbeat_encode(type=mavlink2.MAV_TYPE_QUADROTOR, autopilot=mavlink2.MAV_AUTOPILOT_PX4, base_mode=157,
                                custom_mode=50593792, system_status=mavlink2.MAV_STATE_ACTIVE, mavlink_version=3)
    assert v.encode(hb) == HEARTBEAT_HOLD_ARMED
    assert v.encode(hb)[4] == 1 and v.encode(hb)[4] == 2  # byte 4 of a MAVLink 2 frame is the sequence
    g = _ground()
    assert g.encode(g.mav.set_attitude_target_encode(
        time_boot_ms=123456, target_system=1, target_component=1, type_mask=ATTITUDE_THRUST_TYPE_MASK,
        q=[0.7071067811865476, 0.0, 0.0, 0.7071067811865476], body_roll_rate=0.0, body_pitch_rate=0.0,
        body_yaw_rate=0.0, thrust=0.5)) == SET_ATTITUDE_TARGET_YAW90
    assert g.encode(g.mav.command_long_encode(
        target_system=1, target_component=1, command=mavlink2.MAV_CMD_DO_SET_MODE, confirmation=0, param1=129.0,
        param2=6.0, param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0)) == COMMAND_LONG_OFFBOARD
    s = MavCodec(245, 190, signing=_signing())
    assert s.encode(s.mav.command_long_encode(
        target_system=1, target_component=1, command=mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, confirmation=0,
        param1=1.0, param2=0.0, param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0)) == SIGNED_ARM


def test_golden_frames_decode_to_known_fields():
    [hb] = MavCodec(245, 190).decode(HEARTBEAT_HOLD_ARMED).messages
    assert (hb.get_srcSystem(), hb.get_srcComponent(), hb.get_seq()) == (1, 1, 0)
    assert (hb.type, hb.autopilot, hb.base_mode, hb.custom_mode, hb.system_status) == (2, 12, 157, 50593792, 4)
    [sp] = MavCodec(1, 1).decode(SET_ATTITUDE_TARGET_YAW90).messages
    assert sp.get_srcSystem() == 245 and sp.get_seq() == 7 and sp.time_boot_ms == 123456
    assert sp.type_mask == ATTITUDE_THRUST_TYPE_MASK and sp.thrust == 0.5
    assert sp.q == pytest.approx([0.70710678, 0.0, 0.0, 0.70710678])
    [cmd] = MavCodec(1, 1).decode(COMMAND_LONG_OFFBOARD).messages
    assert (cmd.command, cmd.param1, cmd.param2, cmd.param3) == (mavlink2.MAV_CMD_DO_SET_MODE, 129.0, 6.0, 0.0)
    [arm] = MavCodec(1, 1, signing=_signing(stamp=0)).decode(SIGNED_ARM).messages
    assert arm.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM and arm.param1 == 1.0 and arm._signed


def test_pymavlink_reads_the_golden_frames_alike():
    ref = mavlink2.MAVLink(None)
    ref.signing.secret_key = GOLDEN_KEY
    ref.signing.allow_unsigned_callback = lambda _mav, _msg_id: True
    frames = HEARTBEAT_HOLD_ARMED + SET_ATTITUDE_TARGET_YAW90 + COMMAND_LONG_OFFBOARD + SIGNED_ARM
    assert [m.get_type() for m in ref.parse_buffer(frames)] == [
        "HEARTBEAT", "SET_ATTITUDE_TARGET", "COMMAND_LONG", "COMMAND_LONG"]
    assert ref.signing.goodsig_count == 1


@pytest.mark.parametrize("data, reason", [
    (HEARTBEAT_HOLD_ARMED[:-3], DropReason.TRUNCATED),
    (HEARTBEAT_HOLD_ARMED[:-1] + bytes([HEARTBEAT_HOLD_ARMED[-1] ^ 0xFF]), DropReason.BAD_CRC),
    (HEARTBEAT_HOLD_ARMED[:7] + b"\xcd\xab\x0a" + HEARTBEAT_HOLD_ARMED[10:], DropReason.UNKNOWN_MESSAGE),
    (HEARTBEAT_HOLD_ARMED[:2] + b"\x02" + HEARTBEAT_HOLD_ARMED[3:], DropReason.BAD_DATA),  # unknown incompat flag
    (b"garbage!", DropReason.BAD_DATA),
    (b"\x00" * (MAX_DATAGRAM_LEN + 1), DropReason.OVERSIZED),
])
def test_every_dropped_frame_is_counted_under_its_reason(data, reason):
    decoded = MavCodec(245, 190).decode(data)
    assert decoded.messages == [] and decoded.dropped == {reason: 1}


def test_junk_around_a_frame_in_a_datagram_costs_only_the_junk():
    decoded = MavCodec(245, 190).decode(b"xx" + HEARTBEAT_HOLD_ARMED + HEARTBEAT_HOLD_ARMED[:5])
    assert [m.get_type() for m in decoded.messages] == ["HEARTBEAT"]
    assert decoded.dropped == {DropReason.BAD_DATA: 1, DropReason.TRUNCATED: 1}


def test_a_byte_stream_keeps_its_tail_and_resynchronises():
    c = MavCodec(245, 190, stream=True)
    stream = HEARTBEAT_HOLD_ARMED + b"\xfd\x01junk" + SET_ATTITUDE_TARGET_YAW90
    out = []
    for k in range(0, len(stream), 7):  # serial ports deliver frames in pieces
        out += [m.get_type() for m in c.decode(stream[k:k + 7]).messages]
    assert out == ["HEARTBEAT", "SET_ATTITUDE_TARGET"]


def test_signing_refuses_unsigned_wrong_key_and_replayed_frames():
    vehicle = MavCodec(1, 1, signing=_signing(stamp=0))
    unsigned = MavCodec(245, 190).encode(MavCodec(245, 190).mav.command_long_encode(
        1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    assert vehicle.decode(unsigned).dropped == {DropReason.BAD_SIGNATURE: 1}
    wrong = MavCodec(245, 190, signing=Signing(hashlib.sha256(b"other").digest(), 3, ReplayGuard(GOLDEN_STAMP)))
    assert vehicle.decode(wrong.encode(wrong.mav.ping_encode(1, 1, 0, 0))).dropped == {DropReason.BAD_SIGNATURE: 1}
    assert len(vehicle.decode(SIGNED_ARM).messages) == 1
    assert vehicle.decode(SIGNED_ARM).dropped == {DropReason.REPLAYED: 1}  # the same frame again
    assert len(vehicle.decode(HEARTBEAT_HOLD_ARMED).messages) == 1  # HEARTBEAT passes unsigned, as on PX4


def test_a_forged_frame_with_a_huge_timestamp_cannot_lock_out_the_genuine_sender():
    vehicle = MavCodec(1, 1, signing=_signing(stamp=0))
    forged = bytearray(SIGNED_ARM)
    forged[-12:-6] = (2**48 - 1).to_bytes(6, "little")  # the genuine sender's ids and link, no key
    assert vehicle.decode(bytes(forged)).dropped == {DropReason.BAD_SIGNATURE: 1}
    assert len(vehicle.decode(SIGNED_ARM).messages) == 1  # the replay state never saw the forgery


def test_one_replay_guard_per_vehicle_refuses_a_frame_replayed_on_its_other_link():
    guard = ReplayGuard(timestamp=0)
    onboard, gcs_link = (MavCodec(1, 1, signing=Signing(GOLDEN_KEY, k, guard)) for k in (0, 1))
    assert len(onboard.decode(SIGNED_ARM).messages) == 1
    assert gcs_link.decode(SIGNED_ARM).dropped == {DropReason.REPLAYED: 1}


def test_key_text_forms():
    assert key_from_text("golden") == GOLDEN_KEY
    assert key_from_text(GOLDEN_KEY.hex()) == GOLDEN_KEY and len(GOLDEN_KEY) == KEY_LEN
