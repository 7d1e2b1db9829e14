"""An agent host's MAVLink input of one tick, for all its agents at once (issue 31.1).

Every agent's link is drained in turn (its own socket, its own vehicle): a datagram that is one plain frame of the
fixed-rate streams (LOCAL_POSITION_NED, ATTITUDE_QUATERNION: unsigned, whole, CRC valid) is checked and counted by
its link (`MavlinkLink.accept_frame`: the vehicle's system and address, sequence, tlog) and kept; every other
datagram goes the whole way (`MavlinkLink.accept`, then `VehicleView.handle`). Then the kept frames of each kind are
unpacked in one structured array (`gcs.mavlink.fixed_frames`) and converted to the swarm frame on (N, 3) arrays
(NED -> ENU about each vehicle's origin; FRD/NED quaternion -> FLU/ENU, its Euler angles row by row), and each
agent's view takes its rows in the order they arrived (`VehicleView.take_local_position`, `take_attitude`): the
same values, to the bit, as the per-message handlers give (tests/agent/test_intake.py). A link that verifies
signatures, or a byte stream, is read the whole way.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np

from gcs.control.frames import ned_to_enu, quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.mavlink.fixed_frames import FixedFrames
from gcs.mavlink.px4 import mavlink2

if TYPE_CHECKING:
    from .loop import Agent

LOCAL_POSITION_NED = mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED
ATTITUDE_QUATERNION = mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
_TYPES = {LOCAL_POSITION_NED: mavlink2.MAVLink_local_position_ned_message,
          ATTITUDE_QUATERNION: mavlink2.MAVLink_attitude_quaternion_message}
_CRC_EXTRAS = {msg_id: t.crc_extra for msg_id, t in _TYPES.items()}
NOT_AN_ATTITUDE = np.full(3, np.nan)  # what a refused (non-finite) sample hands the view, which keeps its last


class HostIntake:
    """`drain(agents)`: every agent's waiting MAVLink input, the fixed-rate streams unpacked together."""

    def __init__(self) -> None:
        self._frames = {msg_id: FixedFrames(t) for msg_id, t in _TYPES.items()}
        self._kept: dict[int, list[tuple[Agent, bytes, float]]] = {msg_id: [] for msg_id in _TYPES}

    def drain(self, agents: Sequence["Agent"]) -> None:
        """Each agent's input, its view's clock read as `Agent.serve` reads it (the link keeps its own)."""
        for a in agents:
            msgs, frames = a.link.drain(_CRC_EXTRAS)
            now, view = a.clock.now(), a.view
            for msg in msgs:
                view.handle(msg, now)
            for msg_id, plain in frames.items():
                self._kept[msg_id].extend((a, frame, now) for frame in plain)
        self._positions()
        self._attitudes()

    def _positions(self) -> None:
        kept = self._kept[LOCAL_POSITION_NED]
        if not kept:
            return
        rows = self._frames[LOCAL_POSITION_NED].rows([data for _, data, _ in kept])
        ned = np.column_stack([rows["x"], rows["y"], rows["z"]]).astype(float)
        vel = np.column_stack([rows["vx"], rows["vy"], rows["vz"]]).astype(float)
        finite = (np.isfinite(ned).all(axis=1) & np.isfinite(vel).all(axis=1)).tolist()
        origins = np.array([a.view.origin_enu_m for a, _, _ in kept], dtype=float)
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite row is computed, then refused
            p, v = origins + ned_to_enu(ned), ned_to_enu(vel)  # `local_ned_to_world`, for every row at once
        boot = rows["time_boot_ms"].tolist()
        for k, (a, _, now) in enumerate(kept):
            a.view.take_local_position(now, boot[k], p[k], v[k], finite[k])
        kept.clear()

    def _attitudes(self) -> None:
        kept = self._kept[ATTITUDE_QUATERNION]
        if not kept:
            return
        rows = self._frames[ATTITUDE_QUATERNION].rows([data for _, data, _ in kept])
        q = np.column_stack([rows["q1"], rows["q2"], rows["q3"], rows["q4"]]).astype(float)
        finite = np.isfinite(q).all(axis=1).tolist()
        with np.errstate(invalid="ignore", over="ignore"):  # a non-finite row is computed, then refused
            q_enu = quat_ned_frd_to_enu_flu(q)  # sums and products: the same bits on arrays as on floats
        for k, (a, _, now) in enumerate(kept):
            # the Euler angles row by row, on floats as the per-message handler takes them: numpy's vectorised
            # arcsin and arctan2 may differ from `math`'s in the last bit on some CPUs (AVX-512)
            a.view.take_attitude(now, quat_to_euler(q_enu[k]) if finite[k] else NOT_AN_ATTITUDE, finite[k])
        kept.clear()
