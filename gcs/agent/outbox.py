"""An agent host's SET_ATTITUDE_TARGETs of one tick, encoded for all its agents at once (issue 31.1).

Each agent's client hands its setpoint over (`VehicleClient.setpoint(..., outbox)`) instead of encoding it; once
every agent has one, the ENU/FLU -> NED/FRD quaternions are converted on one (N, 4) array, the payloads packed as
one structured array and each frame sent by its own link, from its own socket, with its own next sequence number
(`MavlinkLink.send_frame`: counted and recorded as any frame it sends): the bytes `VehicleClient` would have sent
(tests/agent/test_outbox.py). The host sends them all before any agent publishes its estimate, so a setpoint
leaves as early as before or earlier. A link that signs, or a byte stream, sends its own frame at once.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gcs.control.frames import quat_enu_flu_to_ned_frd
from gcs.mavlink.fixed_frames import FixedFrames
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, mavlink2

if TYPE_CHECKING:
    from .ports import VehicleLink


class SetpointOutbox:
    """`add` each agent's setpoint of the tick, then `send` them all."""

    def __init__(self) -> None:
        self._frames = FixedFrames(mavlink2.MAVLink_set_attitude_target_message)
        self._queued: list[tuple[VehicleLink, int, np.ndarray, float]] = []

    @staticmethod
    def takes(link: "VehicleLink") -> bool:
        """A link whose frames may be packed here: one that signs nothing, on datagrams."""
        return link.codec.signing is None and not link.codec.stream

    def add(self, link: "VehicleLink", time_boot_ms: int, q_enu_flu: np.ndarray, thrust: float) -> None:
        self._queued.append((link, time_boot_ms, q_enu_flu, thrust))

    def send(self) -> int:
        """Every setpoint added since the last call, each by its link, in the order added; how many."""
        queued = self._queued
        if not queued:
            return 0
        rows = self._frames.payloads(len(queued))
        rows["time_boot_ms"] = [t for _, t, _, _ in queued]
        rows["q"] = quat_enu_flu_to_ned_frd(np.array([q for _, _, q, _ in queued], dtype=float))
        rows["thrust"] = [thrust for _, _, _, thrust in queued]
        links = [link for link, _, _, _ in queued]
        rows["target_system"] = [link.target_system for link in links]
        rows["target_component"] = [link.target_component for link in links]
        rows["type_mask"] = ATTITUDE_THRUST_TYPE_MASK
        frames = self._frames.frames(rows, [link.codec.next_seq() for link in links],
                                     [link.codec.system_id for link in links],
                                     [link.codec.mav.srcComponent for link in links])
        for link, frame in zip(links, frames):
            link.send_frame(frame)
        queued.clear()
        return len(frames)
