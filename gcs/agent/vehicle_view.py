"""The agent's latest knowledge of its vehicle, fed by one dispatch table of MAVLink handlers."""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gcs.control.frames import quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.mavlink.swarm_frame import global_to_world, local_ned_to_world

from .timesync import TimeSync

CENTI_PERCENT = 10_000.0  # SYS_STATUS.drop_rate_comm unit (c%)

log = logging.getLogger(__name__)


@dataclass
class VehicleView:
    """frame 'origin': position from LOCAL_POSITION_NED placed at origin_enu_m; frame 'global': from
    GLOBAL_POSITION_INT against the swarm's geodetic reference (lat0, lon0, alt0)."""

    origin_enu_m: np.ndarray
    component_id: int = mavlink2.MAV_COMP_ID_AUTOPILOT1
    frame: str = "origin"
    reference: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heartbeat_at: float | None = None
    frame_at: float | None = None  # any frame from the vehicle (the link is alive)
    autopilot: int | None = None
    mode: Px4Mode | None = None
    mode_streak: int = 0  # consecutive heartbeats reporting this mode
    heartbeat_count: int = 0
    armed: bool = False
    system_status: int = 0
    landed_state: int = mavlink2.MAV_LANDED_STATE_UNDEFINED
    p: np.ndarray | None = None  # world ENU (m)
    v: np.ndarray | None = None
    state_at: float | None = None  # local monotonic time the latest position sample arrived
    state_boot_ms: int = -1  # the vehicle's time_boot_ms of that sample (older samples are dropped)
    state_count: int = 0
    stale_samples: int = 0  # position samples older than one already used (reordered by the link)
    timesync: TimeSync = field(default_factory=TimeSync)
    timesync_requests: list[int] = field(default_factory=list)  # the vehicle's TIMESYNC ts1 to answer
    uplink_loss: float | None = None  # the vehicle's count of our lost frames (SYS_STATUS.drop_rate_comm)
    eta: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))  # world ENU / body FLU
    acks: dict[int, tuple[int, float]] = field(default_factory=dict)  # command -> (result, time)

    @property
    def sample_time(self) -> float | None:
        """When the vehicle took the latest position sample, in local time (None before TIMESYNC)."""
        return self.timesync.local_time(self.state_boot_ms) if self.state_boot_ms >= 0 else None

    def handle(self, msg: "mavlink2.MAVLink_message", now: float) -> None:
        self.frame_at = now
        handler = _HANDLERS.get(msg.get_msgId())
        if handler is not None:
            handler(self, msg, now)


def _heartbeat(v: VehicleView, m, now: float) -> None:
    if m.get_srcComponent() != v.component_id:
        return
    v.heartbeat_at = now
    v.autopilot = m.autopilot
    v.armed = bool(m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
    mode = Px4Mode.from_custom_mode(m.custom_mode) if m.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
    v.mode_streak = v.mode_streak + 1 if mode is v.mode else 1
    v.mode = mode
    v.heartbeat_count += 1
    v.system_status = m.system_status


def _local_position(v: VehicleView, m, now: float) -> None:
    vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
    if v.frame != "origin" or not all(map(math.isfinite, vals)) or not _newer(v, m.time_boot_ms):
        return
    v.p, v.v = local_ned_to_world(np.array(vals[:3]), np.array(vals[3:]), v.origin_enu_m)
    _new_state(v, now, m.time_boot_ms)


def _global_position(v: VehicleView, m, now: float) -> None:
    if v.frame != "global" or not _newer(v, m.time_boot_ms):
        return
    v.p, v.v = global_to_world(m.lat, m.lon, m.alt, (m.vx, m.vy, m.vz), v.reference)
    _new_state(v, now, m.time_boot_ms)


def _newer(v: VehicleView, time_boot_ms: int) -> bool:
    """A link that reorders may deliver an old sample after a new one: keep the newest."""
    if time_boot_ms <= v.state_boot_ms:
        v.stale_samples += 1
        return False
    return True


def _new_state(v: VehicleView, now: float, time_boot_ms: int) -> None:
    v.state_at, v.state_boot_ms = now, time_boot_ms
    v.state_count += 1


def _attitude_quaternion(v: VehicleView, m, now: float) -> None:
    q = (m.q1, m.q2, m.q3, m.q4)
    if all(map(math.isfinite, q)):  # on floats: 50 a second per vehicle
        v.eta = quat_to_euler(quat_ned_frd_to_enu_flu(np.array(q)))


def _extended_sys_state(v: VehicleView, m, now: float) -> None:
    v.landed_state = m.landed_state


def _command_ack(v: VehicleView, m, now: float) -> None:
    v.acks[m.command] = (m.result, now)


def _timesync(v: VehicleView, m, now: float) -> None:
    if m.tc1 == 0:
        v.timesync_requests.append(m.ts1)  # the vehicle asks: the client answers
    else:
        v.timesync.on_reply(m.tc1, m.ts1, now)


def _sys_status(v: VehicleView, m, now: float) -> None:
    if 0 <= m.drop_rate_comm <= CENTI_PERCENT:
        v.uplink_loss = m.drop_rate_comm / CENTI_PERCENT


def _statustext(v: VehicleView, m, now: float) -> None:
    text = m.text if isinstance(m.text, str) else m.text.decode(errors="replace")
    log.info("vehicle says: %s", text.rstrip("\x00"))


_HANDLERS: dict[int, Callable[[VehicleView, object, float], None]] = {
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attitude_quaternion,
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    mavlink2.MAVLINK_MSG_ID_COMMAND_ACK: _command_ack,
    mavlink2.MAVLINK_MSG_ID_STATUSTEXT: _statustext,
    mavlink2.MAVLINK_MSG_ID_TIMESYNC: _timesync,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
}
