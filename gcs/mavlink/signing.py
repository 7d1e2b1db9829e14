"""MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html) on pymavlink's codec.

The 32-byte secret key comes from a file or an environment variable named in the scenario, never
from the scenario itself. A key given as 64 hex digits is used as is; any other text is hashed with
SHA-256 (MAVProxy's `signing setup <passphrase>` convention).
"""
from __future__ import annotations

import hashlib
import os
import time
from dataclasses import dataclass
from pathlib import Path

from .px4 import mavlink2

KEY_LEN = 32
SIGNING_EPOCH_S = 1420070400  # 2015-01-01 00:00:00 UTC
TIMESTAMP_UNITS_PER_S = 100_000  # 10 us
# Frames PX4 accepts unsigned even when signing is enforced (mavlink_sign_control.cpp), plus HEARTBEAT
# so that a ground station still sees the vehicle and the vehicle still sees a GCS.
UNSIGNED_ALLOWED = frozenset({
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink2.MAVLINK_MSG_ID_RADIO_STATUS,
    mavlink2.MAVLINK_MSG_ID_ADSB_VEHICLE,
    mavlink2.MAVLINK_MSG_ID_COLLISION,
})


class SigningError(ValueError):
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


def enable_signing(mav: "mavlink2.MAVLink", key: bytes, link_id: int, *, enforce: bool) -> None:
    """Sign every outgoing frame; with `enforce`, accept unsigned frames only for UNSIGNED_ALLOWED."""
    if len(key) != KEY_LEN:
        raise SigningError(f"signing key must be {KEY_LEN} bytes, got {len(key)}")
    mav.signing.secret_key = key
    mav.signing.link_id = link_id & 0xFF
    mav.signing.sign_outgoing = True
    mav.signing.timestamp = max(mav.signing.timestamp, signing_timestamp(time.time()))
    mav.signing.allow_unsigned_callback = (
        (lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED) if enforce else (lambda _mav, _msg_id: True))


def disable_signing(mav: "mavlink2.MAVLink") -> None:
    mav.signing.secret_key = None
    mav.signing.sign_outgoing = False
    mav.signing.allow_unsigned_callback = None
