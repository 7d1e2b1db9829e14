"""The agent's latest knowledge of its vehicle, fed by one dispatch table of MAVLink handlers."""
from __future__ import annotations

import logging
import math
import struct
from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gcs.control.frames import quat_ned_frd_to_enu_flu, quat_to_euler
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.mavlink.swarm_frame import global_to_world, local_ned_to_world

from .timesync import TimeSync

CENTI_PERCENT = 10_000.0  # SYS_STATUS.drop_rate_comm unit (c%)
TEXTS_KEPT = 8  # the vehicle's latest STATUSTEXT messages, for the reasons an agent gives
RECENT_TEXT_S = 3.0  # a warning this recent explains what the vehicle just did
# PARAM_VALUE carries every integer type bytewise in its float field, as PX4 sends them
_INT_PARAM_TYPES = {mavlink2.MAV_PARAM_TYPE_UINT8: "<B", mavlink2.MAV_PARAM_TYPE_INT8: "<b",
                    mavlink2.MAV_PARAM_TYPE_UINT16: "<H", mavlink2.MAV_PARAM_TYPE_INT16: "<h",
                    mavlink2.MAV_PARAM_TYPE_UINT32: "<I", mavlink2.MAV_PARAM_TYPE_INT32: "<i"}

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
    armed_streak: int = 0  # consecutive heartbeats reporting this arming state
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
    # what the preflight gate reads (None: not seen yet)
    vehicle_type: int | None = None  # HEARTBEAT.type (MAV_TYPE)
    params: dict[str, float] = field(default_factory=dict)  # PARAM_VALUE by name, integers decoded
    sensors: tuple[int, int, int] | None = None  # SYS_STATUS sensor bits: present, enabled, healthy
    battery: float | None = None  # remaining charge 0..1 (SYS_STATUS / BATTERY_STATUS; None: unknown)
    estimator_flags: int | None = None  # ESTIMATOR_STATUS.flags
    gps_fix: int | None = None  # GPS_RAW_INT.fix_type
    gps_satellites: int | None = None
    flight_sw_version: int | None = None  # AUTOPILOT_VERSION.flight_sw_version
    texts: deque = field(default_factory=lambda: deque(maxlen=TEXTS_KEPT))  # (time, severity, text)

    def recent_warning(self, now: float, since: float | None = None) -> str:
        """The vehicle's latest warning (or worse) of the last few seconds, "" if none: why it did what it did.
        `since`: what it said since then instead, notices and information included (PX4 tells an auto-disarm
        as information)."""
        for t, severity, text in reversed(self.texts):
            if since is not None:
                if t >= since and severity <= mavlink2.MAV_SEVERITY_INFO:
                    return text
            elif now - t <= RECENT_TEXT_S and severity <= mavlink2.MAV_SEVERITY_WARNING:
                return text
        return ""

    @property
    def sample_time(self) -> float | None:
        """When the vehicle took the latest position sample, in local time (None before TIMESYNC)."""
        return self.timesync.local_time(self.state_boot_ms) if self.state_boot_ms >= 0 else None

    def handle(self, msg: "mavlink2.MAVLink_message", now: float) -> None:
        self.frame_at = now
        handler = _HANDLERS.get(msg.get_msgId())
        if handler is not None:
            handler(self, msg, now)

    # what LOCAL_POSITION_NED and ATTITUDE_QUATERNION say, decoded here or for a host's agents at once (`intake`)
    def take_local_position(self, now: float, time_boot_ms: int, p: np.ndarray, v: np.ndarray, finite: bool) -> None:
        """A position sample, already in the swarm frame (`local_ned_to_world`); `finite`: all six values were."""
        self.frame_at = now
        if self.frame != "origin" or not finite or not _newer(self, time_boot_ms):
            return
        self.p, self.v = p, v
        _new_state(self, now, time_boot_ms)

    def take_attitude(self, now: float, eta: np.ndarray, finite: bool) -> None:
        """An attitude sample, already world ENU / body FLU Euler angles; `finite`: its quaternion was."""
        self.frame_at = now
        if finite:
            self.eta = eta


def _heartbeat(v: VehicleView, m, now: float) -> None:
    if m.get_srcComponent() != v.component_id:
        return
    v.heartbeat_at = now
    v.autopilot = m.autopilot
    v.vehicle_type = m.type
    armed = bool(m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED)
    v.armed_streak = v.armed_streak + 1 if armed == v.armed else 1
    v.armed = armed
    mode = Px4Mode.from_custom_mode(m.custom_mode) if m.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else None
    v.mode_streak = v.mode_streak + 1 if mode is v.mode else 1
    v.mode = mode
    v.heartbeat_count += 1
    v.system_status = m.system_status


def _local_position(v: VehicleView, m, now: float) -> None:
    vals = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
    if v.frame != "origin" or not all(map(math.isfinite, vals)):
        return
    p, vel = local_ned_to_world(np.array(vals[:3]), np.array(vals[3:]), v.origin_enu_m)
    v.take_local_position(now, m.time_boot_ms, p, vel, True)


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
        v.take_attitude(now, quat_to_euler(quat_ned_frd_to_enu_flu(np.array(q))), True)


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
    v.sensors = (m.onboard_control_sensors_present, m.onboard_control_sensors_enabled,
                 m.onboard_control_sensors_health)
    if 0 <= m.battery_remaining <= 100:
        v.battery = m.battery_remaining / 100.0


def _battery_status(v: VehicleView, m, now: float) -> None:
    if m.id == 0 and 0 <= m.battery_remaining <= 100:
        v.battery = m.battery_remaining / 100.0


def _estimator_status(v: VehicleView, m, now: float) -> None:
    v.estimator_flags = m.flags


def _gps_raw_int(v: VehicleView, m, now: float) -> None:
    v.gps_fix, v.gps_satellites = m.fix_type, m.satellites_visible


def _autopilot_version(v: VehicleView, m, now: float) -> None:
    v.flight_sw_version = m.flight_sw_version


def _param_value(v: VehicleView, m, now: float) -> None:
    name = m.param_id if isinstance(m.param_id, str) else m.param_id.decode(errors="replace")
    value = m.param_value
    fmt = _INT_PARAM_TYPES.get(m.param_type)
    if fmt is not None:
        value = float(struct.unpack(fmt, struct.pack("<f", value)[:struct.calcsize(fmt)])[0])
    if math.isfinite(value):
        v.params[name.rstrip("\x00")] = value


def _statustext(v: VehicleView, m, now: float) -> None:
    text = (m.text if isinstance(m.text, str) else m.text.decode(errors="replace")).rstrip("\x00")
    v.texts.append((now, m.severity, text))
    log.info("vehicle says: %s", text)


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
    mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    mavlink2.MAVLINK_MSG_ID_ESTIMATOR_STATUS: _estimator_status,
    mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw_int,
    mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
    mavlink2.MAVLINK_MSG_ID_PARAM_VALUE: _param_value,
}
