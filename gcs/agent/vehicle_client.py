"""The agent's commands to its vehicle: the encoder twin of `VehicleView`. Keyword fields, named
constants, the one ENU/FLU -> NED/FRD conversion of a setpoint."""
from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np

from gcs.control.frames import quat_enu_flu_to_ned_frd
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, MESSAGE_INTERVAL_DISABLE_US, ONBOARD_STREAM_RATES_HZ, mavlink2

from .offboard import Command
from .ports import VehicleLink
from .timesync import NS_PER_S
from .vehicle_view import VehicleView

if TYPE_CHECKING:
    from .outbox import SetpointOutbox

HEARTBEAT_PERIOD_S = 1.0
US_PER_S = 1e6
MS_PER_S = 1000.0
ATTITUDE_LOG_HZ = 50.0  # ATTITUDE_QUATERNION, recorded for the attitude figures
SYS_STATE_HZ = 5.0  # EXTENDED_SYS_STATE: landed state, so a rejoining agent never idles a flying vehicle
STATE_STREAM = {  # the position source of each swarm-frame mode
    "origin": mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "global": mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
}
# What the agent reads besides its position stream (COMMAND_ACK and STATUSTEXT are not streams).
CONSUMED_STREAMS = (
    mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    mavlink2.MAVLINK_MSG_ID_TIMESYNC,
    mavlink2.MAVLINK_MSG_ID_SYS_STATUS,  # drop_rate_comm: what our setpoints lose on the way
)
ACK_RETRY_S = 0.5  # a request without its acknowledgement is sent again after this long


def unused_streams(frame: str) -> tuple[int, ...]:
    """Every stream PX4's onboard link sends by default that this agent does not read: switched off, so the
    vehicle encodes and the agent parses only what it uses."""
    keep = {*CONSUMED_STREAMS, *STATE_STREAM.values()}
    return tuple(m for m in ONBOARD_STREAM_RATES_HZ if m not in keep)


class VehicleClient:
    def __init__(self, link: VehicleLink, boot_s: float) -> None:
        self.link = link
        self._boot_s = boot_s
        self._last_heartbeat = -np.inf
        self._requests: deque[Command] = deque()  # stream-rate requests, acknowledged one at a time
        self._request_sent: float | None = None
        self.request_retries = 0

    def send_periodic(self, now: float, view: VehicleView) -> None:
        """What the link needs every tick: our heartbeat, TIMESYNC, the next stream request."""
        self.heartbeat(now)
        self.timesync(now, view)
        self.service(now, view)

    def heartbeat(self, now: float) -> None:
        """Our GCS HEARTBEAT, once a second (PX4 counts type GCS from any sysid as a ground station)."""
        if now - self._last_heartbeat < HEARTBEAT_PERIOD_S:
            return
        self._last_heartbeat = now
        self.link.send(self.link.mav.heartbeat_encode(
            type=mavlink2.MAV_TYPE_GCS, autopilot=mavlink2.MAV_AUTOPILOT_INVALID, base_mode=0, custom_mode=0,
            system_status=mavlink2.MAV_STATE_ACTIVE))

    def command(self, cmd: Command) -> None:
        p = cmd.params
        self.link.send(self.link.mav.command_long_encode(
            target_system=self.link.target_system, target_component=self.link.target_component,
            command=cmd.command, confirmation=0,
            param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4], param6=p[5], param7=p[6]))

    def request_message(self, msg_id: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE: the vehicle sends `msg_id` once (PX4 answers it for any message it streams)."""
        self.command(Command(mavlink2.MAV_CMD_REQUEST_MESSAGE, (float(msg_id), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))

    def read_param(self, name: str) -> None:
        """PARAM_REQUEST_READ by name; the vehicle answers with PARAM_VALUE."""
        self.link.send(self.link.mav.param_request_read_encode(
            target_system=self.link.target_system, target_component=self.link.target_component,
            param_id=name.encode(), param_index=-1))

    def set_interval(self, msg_id: int, rate_hz: float | None) -> None:
        """Ask for a stream at rate_hz, or switch it off with None (queued until acknowledged)."""
        interval_us = MESSAGE_INTERVAL_DISABLE_US if rate_hz is None else US_PER_S / rate_hz
        self._requests.append(Command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                                      (float(msg_id), interval_us, 0.0, 0.0, 0.0, 0.0, 0.0)))

    def service(self, now: float, view: VehicleView) -> None:
        """Send the next request once the previous one is acknowledged (PX4's ACK names only the command,
        so they go one at a time); re-send one that got no answer; never re-send an acknowledged one."""
        if not self._requests:
            return
        head = self._requests[0]
        if self._request_sent is not None:
            ack = view.acks.get(head.command)
            if ack is not None and ack[1] >= self._request_sent:
                self._requests.popleft()  # answered (a refusal is final too: asking again changes nothing)
                self._request_sent = None
                self.service(now, view)
                return
            if now - self._request_sent < max(ACK_RETRY_S, 3 * (view.timesync.rtt_s or 0.0)):
                return
            self.request_retries += 1
        self.command(head)
        self._request_sent = now

    @property
    def requests_pending(self) -> int:
        return len(self._requests)

    def request_streams(self, frame: str, telemetry_hz: float) -> None:
        for name, msg_id in STATE_STREAM.items():
            self.set_interval(msg_id, telemetry_hz if name == frame else None)
        self.set_interval(mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, ATTITUDE_LOG_HZ)
        self.set_interval(mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, SYS_STATE_HZ)
        for msg_id in unused_streams(frame):
            self.set_interval(msg_id, None)

    def timesync(self, now: float, view: VehicleView) -> None:
        """Our TIMESYNC requests (tc1 = 0, ts1 = now in ns), and answers to the vehicle's (PX4 asks too)."""
        now_ns = int(now * NS_PER_S)
        if view.timesync.due(now):
            self.link.send(self.link.mav.timesync_encode(tc1=0, ts1=now_ns))
        for ts1 in view.timesync_requests:
            self.link.send(self.link.mav.timesync_encode(tc1=now_ns, ts1=ts1))
        view.timesync_requests.clear()

    def setpoint(self, now: float, q_enu_flu: np.ndarray, thrust: float, outbox: "SetpointOutbox | None" = None
                 ) -> None:
        """SET_ATTITUDE_TARGET: attitude (unit quaternion w, x, y, z, ENU/FLU) and normalised thrust; with `outbox`
        (a host's), handed to it to be encoded with the other agents' (a link it takes)."""
        time_boot_ms = int((now - self._boot_s) * MS_PER_S) & 0xFFFFFFFF
        if outbox is not None and outbox.takes(self.link):
            outbox.add(self.link, time_boot_ms, q_enu_flu, float(thrust))
            return
        q = quat_enu_flu_to_ned_frd(q_enu_flu)  # the one ENU/FLU -> NED/FRD conversion
        self.link.send(self.link.mav.set_attitude_target_encode(
            time_boot_ms=time_boot_ms, target_system=self.link.target_system,
            target_component=self.link.target_component, type_mask=ATTITUDE_THRUST_TYPE_MASK,
            q=q.tolist(), body_roll_rate=0.0, body_pitch_rate=0.0, body_yaw_rate=0.0,
            thrust=float(thrust)))
