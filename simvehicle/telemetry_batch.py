"""A host's fixed-rate telemetry of one wake, encoded for all its vehicles at once: LOCAL_POSITION_NED and
ATTITUDE_QUATERNION, the streams an agent asks at its control rate (issue 31.1).

Each vehicle's link still decides what is due (its own `StreamScheduler`), and still sends one datagram per
message from its own socket with its own sequence numbers; what is shared is the work between: the frame
conversions (ENU -> NED, FLU -> FRD, Euler -> quaternion) on (N, 3) arrays, the payloads as one structured
array in the wire types, header and CRC per frame (`gcs.mavlink.fixed_frames`). The bytes are the per-vehicle
encoders' (`telemetry.local_position_ned`, `telemetry.attitude_quaternion`): tests/simvehicle/test_telemetry_batch.py.

They are the first thing a wake sends, right after the physics (`SimVehicle.send_fixed_rate`), before the
vehicles' input is read: an agent host that ticks just after the samples finds every vehicle's. A link that signs
is left to its own encoders (`takes`), as is a vehicle alone (nothing to share). The sensor noise of a wake is one
draw shared by every message (`snapshot.WakeNoise`), so a noisy vehicle's telemetry is the same batched or not.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

from gcs.control.frames import enu_to_ned, euler_to_quat, flu_to_frd, quat_enu_flu_to_ned_frd
from gcs.mavlink.codec import MavCodec
from gcs.mavlink.fixed_frames import FixedFrames
from gcs.mavlink.px4 import mavlink2

if TYPE_CHECKING:
    from .snapshot import VehicleSnapshot

LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
REPR_OFFSET_Q = (1.0, 0.0, 0.0, 0.0)  # no offset: as `telemetry.attitude_quaternion` sends it
MIN_VEHICLES = 2  # a host of fewer encodes frame by frame


class FrameLink(Protocol):
    """What the batch needs of a vehicle's link (`MavlinkServer`): its codec (ids, sequence numbers, signing) and a
    way to send a frame packed here."""

    codec: MavCodec

    def send_frame(self, frame: bytes) -> None: ...


class TelemetryBatch:
    """The batched messages due at one wake: `take` them while the vehicles are served, `send` them after."""

    def __init__(self) -> None:
        self._frames = {LOCAL_POSITION_NED: FixedFrames(mavlink2.MAVLink_local_position_ned_message),
                        ATTITUDE_QUATERNION: FixedFrames(mavlink2.MAVLink_attitude_quaternion_message)}
        self.kinds = frozenset(self._frames)
        self._due: dict[int, list[tuple[FrameLink, VehicleSnapshot]]] = {m: [] for m in self._frames}

    def takes(self, msg_id: int, server: FrameLink) -> bool:
        """Whether this wake's `msg_id` of this link is encoded with the others' (an unsigned link)."""
        return msg_id in self._due and server.codec.signing is None

    def take(self, msg_id: int, server: FrameLink, snap: "VehicleSnapshot") -> None:
        """`msg_id` is due on `server`'s link at this wake, from `snap` (the wake's noise: `snapshot.WakeNoise`)."""
        self._due[msg_id].append((server, snap))

    def send(self) -> int:
        """Encode and send every message taken since the last call, each link's in the order taken; how many."""
        sent = 0
        for msg_id, due in self._due.items():
            if not due:
                continue
            rows = self._frames[msg_id].payloads(len(due))
            rows["time_boot_ms"] = [snap.time_boot_ms for _, snap in due]
            if msg_id == LOCAL_POSITION_NED:
                p = enu_to_ned(np.array([snap.position_enu() for _, snap in due])
                               - np.array([snap.spawn_m for _, snap in due]))
                v = enu_to_ned(np.array([snap.velocity_enu() for _, snap in due]))
                rows["x"], rows["y"], rows["z"] = p[:, 0], p[:, 1], p[:, 2]
                rows["vx"], rows["vy"], rows["vz"] = v[:, 0], v[:, 1], v[:, 2]
            else:
                q = quat_enu_flu_to_ned_frd(euler_to_quat(np.array([snap.attitude_enu() for _, snap in due])))
                w = flu_to_frd(np.array([snap.rates_flu() for _, snap in due]))
                rows["q1"], rows["q2"], rows["q3"], rows["q4"] = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
                rows["rollspeed"], rows["pitchspeed"], rows["yawspeed"] = w[:, 0], w[:, 1], w[:, 2]
                rows["repr_offset_q"] = REPR_OFFSET_Q
            servers = [server for server, _ in due]
            frames = self._frames[msg_id].frames(rows, [s.codec.next_seq() for s in servers],
                                                 [s.codec.system_id for s in servers],
                                                 [s.codec.mav.srcComponent for s in servers])
            for server, frame in zip(servers, frames):
                server.send_frame(frame)
            sent += len(frames)
            due.clear()
        return sent
