"""Seeded hostile inputs: generated (never hand-listed) payloads for every key the agents and the launcher
listen to, and MAVLink frames a stranger sends to an agent's port."""
from __future__ import annotations

import json
import struct

import numpy as np

from gcs.bus.messages import AgentStatus, Estimate, LeaderState, TopologyAck
from gcs.mavlink.codec import MavCodec
from gcs.mavlink.px4 import Px4Mode, mavlink2

MIB = 1 << 20


def _valid_samples() -> dict[str, bytes]:
    est = Estimate(7, 1.7e9, np.array([4.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]))
    ls = LeaderState(7, 1.7e9, 3.0, np.array([0.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0]), np.zeros(3))
    st = AgentStatus(1, 1.7e9, "flying", "OFFBOARD", True, [4.0, 1.0, 3.0], [0.0] * 3, [4.0, 1.0, 3.0], 1.7e9, 100.0, 11.0)
    return {"estimate": est.encode(), "leader": ls.encode(), "status": st.encode(),
            "ack": TopologyAck(1, 1.7e9).encode(), "start": json.dumps({"t0": 1.7e9}).encode(),
            "topology": json.dumps({"version": 2, "W": [[0, 1], [1, 0]], "B": [1, 0]}).encode()}


def _poison_floats(rng: np.random.Generator, payload: bytes, value: float) -> bytes:
    """A binary payload with one of its doubles replaced (NaN, +-inf, +-1e308)."""
    n_doubles = (len(payload) - 8) // 8
    k = 8 + 8 * int(rng.integers(0, max(1, n_doubles)))
    return payload[:k] + struct.pack("<d", value) + payload[k + 8:]


def _mistyped_json(rng: np.random.Generator, payload: bytes) -> bytes:
    d = json.loads(payload)
    key = list(d)[int(rng.integers(0, len(d)))]
    d[key] = [None, "x", {"deep": [1]}, True, 1e308, -1, [[[]]], "9" * 400][int(rng.integers(0, 8))]
    return json.dumps(d).encode()


def hostile_payloads(rng: np.random.Generator, kind: str, n: int) -> list[bytes]:
    """n hostile payloads for a key carrying `kind` (estimate, leader, status, ack, start, topology)."""
    valid = _valid_samples()[kind]
    out = []
    for _ in range(n):
        r = int(rng.integers(0, 8))
        if r == 0:
            out.append(rng.bytes(int(rng.integers(0, 400))))  # garbage
        elif r == 1:
            out.append(valid[: int(rng.integers(0, len(valid)))])  # truncated
        elif r == 2:
            out.append(valid + rng.bytes(int(rng.integers(1, 64))))  # trailing bytes
        elif r == 3 and valid[:1] in (b"E", b"L"):
            out.append(_poison_floats(rng, valid, float(rng.choice([np.nan, np.inf, -np.inf, 1e308, -1e308]))))
        elif r == 3 or r == 4:
            out.append(_mistyped_json(rng, valid) if valid[:1] == b"{" else b"{" + rng.bytes(50))
        elif r == 5:
            out.append(bytes([valid[0] ^ 0x01]) + valid[1:])  # another kind, or broken JSON
        elif r == 6:
            out.append(b"[" * int(rng.integers(1000, 100_000)))  # deep nesting
        else:
            out.append(b"\x00" * int(rng.integers(1, 3)) * MIB)  # oversized: 1-2 MiB
    return out


def hostile_frames(rng: np.random.Generator, vehicle_sysid: int, n: int) -> list[bytes]:
    """Frames a stranger sends to an agent's MAVLink port: junk, other systems, and the vehicle's own id
    (a HOLD heartbeat, a flood of wrong positions) from the wrong address."""
    spoof, other = MavCodec(vehicle_sysid, 1), MavCodec(77, 1)
    out = []
    for _ in range(n):
        r = int(rng.integers(0, 5))
        if r == 0:
            out.append(rng.bytes(int(rng.integers(1, 300))))
        elif r == 1:
            out.append(other.encode(other.mav.heartbeat_encode(2, 12, 129, Px4Mode.HOLD.custom_mode, 4, 3)))
        elif r == 2:
            out.append(spoof.encode(spoof.mav.heartbeat_encode(2, 12, 129, Px4Mode.HOLD.custom_mode, 4, 3)))
        elif r == 3:
            p = rng.normal(0, 50, 6)
            out.append(spoof.encode(spoof.mav.local_position_ned_encode(int(rng.integers(0, 1 << 31)), *p)))
        else:
            frame = bytearray(spoof.encode(spoof.mav.command_ack_encode(
                mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, 245, 190)))
            frame[-1] ^= 0xFF  # a bad CRC
            out.append(bytes(frame))
    return out
