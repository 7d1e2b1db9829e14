"""MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html) on pymavlink's codec.

The 32-byte secret key comes from a file or an environment variable named in the scenario, never
from the scenario itself. A key given as 64 hex digits is used as is; any other text is hashed with
SHA-256 (MAVProxy's `signing setup <passphrase>` convention).
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

from gcs.errors import InputError

from .px4 import mavlink2

KEY_LEN = 32
SIGNING_EPOCH_S = 1420070400  # 2015-01-01 00:00:00 UTC
TIMESTAMP_UNITS_PER_S = 100_000  # 10 us
SIGNATURE_LEN = 6
NEW_STREAM_MAX_AGE = 60 * TIMESTAMP_UNITS_PER_S  # a stream first seen may be at most a minute behind us
MAX_STREAMS = 1024  # streams remembered per system (a flood of new stream ids cannot grow it without bound)
# Frames PX4 accepts unsigned even when signing is enforced (mavlink_sign_control.cpp), plus HEARTBEAT
# so that a ground station still sees the vehicle and the vehicle still sees a GCS.
UNSIGNED_ALLOWED = frozenset({
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink2.MAVLINK_MSG_ID_RADIO_STATUS,
    mavlink2.MAVLINK_MSG_ID_ADSB_VEHICLE,
    mavlink2.MAVLINK_MSG_ID_COLLISION,
})


class SigningError(InputError):
    """The signing key cannot be loaded; the message says from where and why."""


@dataclass(frozen=True)
class SigningSpec:
    mode: str = "off"  # off | required
    key_env: str = "SWARMLINK_MAVLINK_KEY"  # environment variable holding the key
    key_file: str | None = None  # or a file holding it (takes precedence)

    @property
    def enabled(self) -> bool:
        return self.mode == "required"


def key_from_text(text: str) -> bytes:
    text = text.strip()
    try:
        raw = bytes.fromhex(text)
        if len(raw) == KEY_LEN:
            return raw
    except ValueError:
        pass
    if not text:
        raise SigningError("the signing key is empty")
    return hashlib.sha256(text.encode()).digest()


def load_key(spec: SigningSpec) -> bytes:
    if spec.key_file:
        path = Path(spec.key_file).expanduser()
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise SigningError(f"signing key file {path}: {exc.strerror}") from exc
        return data if len(data) == KEY_LEN else key_from_text(data.decode(errors="replace"))
    text = os.environ.get(spec.key_env)
    if text is None:
        raise SigningError(f"signing is required but ${spec.key_env} is not set (or give mavlink.signing.key_file)")
    return key_from_text(text)


def signing_timestamp(now_wall_s: float) -> int:
    """Signing timestamp: 10 us units since 2015-01-01 UTC."""
    return int((now_wall_s - SIGNING_EPOCH_S) * TIMESTAMP_UNITS_PER_S)


def signature(key: bytes, frame_without_signature: bytes | bytearray) -> bytes:
    """The 48-bit signature: the first 6 bytes of SHA-256(key + header + payload + CRC + link_id + timestamp)."""
    return hashlib.sha256(key + bytes(frame_without_signature)).digest()[:SIGNATURE_LEN]


StreamKey = tuple[int, int, int]  # (link_id, sysid, compid)


@dataclass
class ReplayGuard:
    """Replay protection of one MAVLink system (all its links share one): the last timestamp of each
    signed stream and the local timestamp. Updated only by frames whose signature has been verified."""

    timestamp: int = 0  # local: max(own clock, every accepted frame), the next outgoing stamp
    streams: dict[StreamKey, int] = field(default_factory=dict)

    def accept(self, stream: StreamKey, stamp: int) -> bool:
        last = self.streams.get(stream)
        if last is not None and stamp <= last:
            return False  # old or repeated: a replay
        if last is None and stamp + NEW_STREAM_MAX_AGE < self.timestamp:
            return False  # a new stream more than a minute behind us
        if len(self.streams) >= MAX_STREAMS and stream not in self.streams:
            self.streams.pop(next(iter(self.streams)))
        self.streams[stream] = stamp
        self.timestamp = max(self.timestamp, stamp)
        return True


@dataclass
class Signing:
    """Signing in force on one codec: the key, this link's id, and the system's shared replay guard."""

    key: bytes
    link_id: int
    guard: ReplayGuard
    enforce: bool = True  # refuse unsigned frames except UNSIGNED_ALLOWED

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LEN:
            raise SigningError(f"signing key must be {KEY_LEN} bytes, got {len(self.key)}")
        self.link_id &= 0xFF


def new_signing(key: bytes, link_id: int, now_wall_s: float, guard: ReplayGuard | None = None) -> Signing:
    guard = guard or ReplayGuard()
    guard.timestamp = max(guard.timestamp, signing_timestamp(now_wall_s))
    return Signing(key, link_id, guard)
