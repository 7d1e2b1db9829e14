"""The vehicle's MAVLink 2 edge: a transport it is given, the shared sans-IO codec, a reader that drains
and dispatches by message type through a table, PX4 command semantics (§2.3, §3.4), and the telemetry
streams.

Bad input (malformed datagrams, bad CRC, unknown ids, invalid setpoints) is counted, logged at most
every few seconds, reported as SYS_STATUS.errors_comm, and never applied.
"""
from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np

from gcs.mavlink.codec import MavCodec, SequenceLoss
from gcs.mavlink.endpoint import Transport
from gcs.mavlink.flight_log import CommandRecord
from gcs.mavlink.px4 import (
    COMMAND_INT_ONLY_SENTINEL,
    Px4Mode,
    VehicleEndpoints,
    mavlink2,
)
from gcs.mavlink.signing import KEY_LEN, ReplayGuard, Signing

from .commander import Commander, command_int_params, finite_int
from .ftp import FtpServer
from .log_transfer import LOG_MESSAGES, LogTransfer
from .mission import MissionStore, MissionTransfer
from .param_protocol import ParamLink
from .params import ParamStore
from .mission_flight import Geo
from .setpoint_intake import SetpointIntake, addressed_to
from .state import FlightState
from .streams import ENCODERS, LINK_MODES, StreamScheduler
from .telemetry import POSITION_STREAMS, Identity, Snapshot

if TYPE_CHECKING:
    from .telemetry_batch import TelemetryBatch

log = logging.getLogger(__name__)

REJECT_LOG_PERIOD_S = 5.0
STATUSTEXT_LEN = 50  # STATUSTEXT.text is char[50]


@dataclass
class VehicleContext:
    """What one vehicle's links share: who it is, its state machine, parameters, mission, telemetry and replay
    guard. Per-link protocol state (stream rates, a parameter list being sent, an upload, FTP sessions) stays
    in each `MavlinkServer`."""

    identity: Identity
    fsm: FlightState
    params: ParamStore
    missions: MissionStore
    snapshot: Callable[[], Snapshot]
    replay: ReplayGuard
    journal: list[CommandRecord] = field(default_factory=list)  # commands handled this wake (the flight log's)
    flight_logs: Callable[[], list[Path]] = lambda: []  # its ULogs, oldest first, served by the log protocol
    attitude: Callable[[], np.ndarray] = lambda: np.zeros(3)  # ENU/FLU ZYX now (body-frame setpoints rotate by it)
    geo: Geo = Geo(lat0_deg=0.0, lon0_deg=0.0, alt0_m=0.0, home_alt_m=0.0)  # the world origin, home altitude
    local_origin_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world ENU of its local NED origin


class MavlinkServer:
    def __init__(
        self,
        endpoints: VehicleEndpoints,
        vehicle: VehicleContext,
        now: float,
        transport: Transport,
        link_mode: str = "onboard",
        link_id: int = 0,
        on_signing_key: Callable[[bytes | None], None] | None = None,
    ) -> None:
        self.ep, self.vehicle = endpoints, vehicle
        self.identity, self.fsm, self.snapshot = vehicle.identity, vehicle.fsm, vehicle.snapshot
        self.transport = transport
        self.codec = MavCodec(endpoints.system_id, endpoints.component_id, stream=not transport.datagram)
        self.mav = self.codec.mav  # message builders
        self.replay = vehicle.replay  # one replay guard per vehicle, shared by all its links
        self.uplink = SequenceLoss()  # what the ground's frames lose on the way (SYS_STATUS.drop_rate_comm)
        self.link_id = link_id
        self.streams = StreamScheduler(now, LINK_MODES[link_mode])
        self.param_link = ParamLink(vehicle.params)
        self.logs = LogTransfer(vehicle.flight_logs)
        self.mission = MissionTransfer(vehicle.missions, link_id, endpoints.system_id, endpoints.component_id)
        self.ftp = FtpServer(vehicle.params.typed, vehicle.flight_logs)
        # SETUP_SIGNING provisions one key for every link of the vehicle, as PX4 does
        self._on_signing_key = on_signing_key or self.use_signing_key
        self.rejected: Counter[str] = Counter()
        self.ignored: Counter[str] = Counter()
        self._last_reject_reason = ""
        self._logged_total, self._logged_at = 0, -math.inf
        self.setpoints = SetpointIntake(endpoints=endpoints, vehicle=vehicle, ignored=self.ignored, reject=self._reject)
        self._handlers: dict[str, Callable[[float, mavlink2.MAVLink_message], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "SET_ATTITUDE_TARGET": self.setpoints.on_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self.setpoints.on_position_target,
            "SET_POSITION_TARGET_GLOBAL_INT": self.setpoints.on_position_target,
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
            "PING": self._on_ping,
            "TIMESYNC": self._on_timesync,
            "PARAM_REQUEST_LIST": self._on_param,
            "PARAM_REQUEST_READ": self._on_param,
            "PARAM_SET": self._on_param,
            "FILE_TRANSFER_PROTOCOL": self._on_ftp,
            **{kind: self._on_log for kind in LOG_MESSAGES},
            "SETUP_SIGNING": self._on_setup_signing,
            **{kind: self._on_mission for kind in (
                "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST", "MISSION_REQUEST_INT",
                "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_ACK", "MISSION_SET_CURRENT")},
        }
        self._commands: dict[int, Callable[[float, tuple[float, ...]], tuple[int, list[int]]]] = {
            **Commander(vehicle.fsm, vehicle.missions, vehicle.geo).table,
            mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            mavlink2.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: lambda now, _p: (
                mavlink2.MAV_RESULT_ACCEPTED, [mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION]),
            mavlink2.MAV_CMD_GET_HOME_POSITION: lambda now, _p: (
                mavlink2.MAV_RESULT_ACCEPTED, [mavlink2.MAVLINK_MSG_ID_HOME_POSITION]),
        }

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    # --- reader ---------------------------------------------------------------------------------
    def poll(self, now: float) -> int:
        """Drain the transport, dispatch every valid message; returns the number of reads."""
        reads = self.transport.recv()
        self.process(now, reads)
        return len(reads)

    def process(self, now: float, reads: "Sequence[tuple[bytes, object]]") -> None:
        """Dispatch every valid message of these datagrams (read from this link's transport), in order."""
        for data, addr in reads:
            decoded = self.codec.decode(data)
            for reason, count in decoded.dropped.items():
                self.rejected[reason.value] += count
                self._last_reject_reason = f"{reason.value} from {addr}"
            if not data:
                self._reject("bad_data", f"empty datagram from {addr}")
            if decoded.messages:
                self.transport.reply_to(addr)  # PX4 answers whoever sent the last valid frame
            for msg in decoded.messages:
                self.uplink.see(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
                self._dispatch(now, msg)

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        self.transport.send(self.codec.encode(msg))

    def send_frame(self, frame: bytes) -> None:
        """A frame packed elsewhere with this link's next sequence number (`telemetry_batch`)."""
        self.transport.send(frame)

    def _dispatch(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        kind = msg.get_type()
        handler = self._handlers.get(kind)
        if handler is None:
            self.ignored[kind] += 1
            return
        try:
            handler(now, msg)
        except (ValueError, TypeError, OverflowError) as exc:  # a field pymavlink decoded but we cannot use
            self._reject("bad_field", f"{kind}: {exc}")

    def _reject(self, category: str, reason: str) -> None:
        self.rejected[category] += 1
        self._last_reject_reason = reason

    def log_rejects(self, now: float) -> None:
        """A warning with the counts of what was rejected, when there is something new, at most every few seconds."""
        total = self.rejected_total
        if total != self._logged_total and now - self._logged_at >= REJECT_LOG_PERIOD_S:
            counts = ", ".join(f"{k}={v}" for k, v in sorted(self.rejected.items()))
            log.warning("rejected %d message(s) so far (%s); last: %s", total, counts, self._last_reject_reason)
            self._logged_total, self._logged_at = total, now

    def _for_us(self, target_system: int, target_component: int, allow_broadcast: bool) -> bool:
        return addressed_to(self.ep, target_system, target_component, allow_broadcast)

    # --- message handlers -----------------------------------------------------------------------
    def _on_heartbeat(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if msg.type == mavlink2.MAV_TYPE_GCS:  # §1.4: any sysid counts as a GCS
            self.fsm.on_gcs_heartbeat(now)

    def _on_command_long(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        denied = msg.param5 == COMMAND_INT_ONLY_SENTINEL and msg.param6 == COMMAND_INT_ONLY_SENTINEL  # PX4: COMMAND_INT-only sentinel
        self._command(now, msg, params, denied)

    def _on_command_int(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        params = command_int_params(msg)
        self._command(now, msg, params or (msg.param1, msg.param2, msg.param3, msg.param4, math.nan, math.nan, msg.z),
                      params is None)

    def _command(self, now: float, msg: mavlink2.MAVLink_message, params: tuple[float, ...], denied: bool) -> None:
        cmd = msg.command
        legacy = cmd in (mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION)
        if not self._for_us(msg.target_system, msg.target_component, allow_broadcast=legacy):
            self.ignored["COMMAND(other)"] += 1  # PX4 sends no ACK for commands addressed elsewhere
            return
        followups: list[int] = []
        handler = self._commands.get(cmd)
        if denied:
            result = mavlink2.MAV_RESULT_DENIED
        elif handler is None:
            result = mavlink2.MAV_RESULT_UNSUPPORTED
        else:
            result, followups = handler(now, params)
        self.vehicle.journal.append(CommandRecord(
            t_s=now, command=cmd, params=params, source_system=msg.get_srcSystem(),
            source_component=msg.get_srcComponent(), target_system=msg.target_system,
            target_component=msg.target_component, result=result))
        self.send(self.mav.command_ack_encode(command=cmd, result=result, progress=0, result_param2=0,
                                                  target_system=msg.get_srcSystem(),
                                                  target_component=msg.get_srcComponent()))
        log.info("command %d %s -> %s", cmd, _name(mavlink2.enums["MAV_CMD"], cmd),
                 _name(mavlink2.enums["MAV_RESULT"], result))
        for msg_id in followups:
            self._send_now(msg_id)

    def _cmd_set_message_interval(self, now: float, p: tuple[float, ...]) -> tuple[int, list[int]]:
        ok = self.streams.set_interval(now, finite_int(p[0]), p[1])
        return (mavlink2.MAV_RESULT_ACCEPTED if ok else mavlink2.MAV_RESULT_FAILED), []

    def _cmd_get_message_interval(self, now: float, p: tuple[float, ...]) -> tuple[int, list[int]]:
        msg_id = finite_int(p[0])
        self.send(self.mav.message_interval_encode(message_id=msg_id & 0xFFFF,
                                                       interval_us=self.streams.interval_us(msg_id)))
        return mavlink2.MAV_RESULT_ACCEPTED, []

    def _cmd_request_message(self, now: float, p: tuple[float, ...]) -> tuple[int, list[int]]:
        msg_id = finite_int(p[0])
        if msg_id not in ENCODERS:
            return mavlink2.MAV_RESULT_DENIED, []
        return mavlink2.MAV_RESULT_ACCEPTED, [msg_id]

    def _on_set_mode(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if msg.target_system == self.ep.system_id and msg.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.fsm.request_mode(now, Px4Mode.from_custom_mode(msg.custom_mode))

    def _on_ping(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if msg.target_system == 0:  # a request; PX4 echoes it back addressed to the sender
            self.send(self.mav.ping_encode(time_usec=msg.time_usec, seq=msg.seq,
                                               target_system=msg.get_srcSystem(),
                                               target_component=msg.get_srcComponent()))

    def _on_timesync(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if msg.tc1 == 0:
            self.send(self.mav.timesync_encode(tc1=self.snapshot_time_ns(now), ts1=msg.ts1))

    def snapshot_time_ns(self, now: float) -> int:
        return int((now - self.fsm.boot_s) * 1e9)

    def _on_param(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if not self._for_us(msg.target_system, msg.target_component, allow_broadcast=False):
            return
        before = self.param_link.refused
        replies, changed = self.param_link.handle(msg, self.mav)
        if self.param_link.refused != before:
            self._reject("bad_param", self.param_link.last_refusal)
        if changed:
            self.fsm.behaviour = self.vehicle.params.behaviour
        for reply in replies:
            self.send(reply)

    def _on_ftp(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if not self._for_us(msg.target_system, msg.target_component, allow_broadcast=True):
            return
        for payload in self.ftp.handle(now, bytes(msg.payload)):
            self.send(self.mav.file_transfer_protocol_encode(target_network=0, target_system=msg.get_srcSystem(),
                                                             target_component=msg.get_srcComponent(),
                                                             payload=list(payload)))

    def _on_log(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if not self._for_us(msg.target_system, msg.target_component, allow_broadcast=False):
            self.ignored["LOG(other)"] += 1
            return
        for reply in self.logs.handle(msg, self.mav):
            self.send(reply)

    def _on_mission(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if not self.mission.for_us(msg):
            return
        for reply in self.mission.handle(now, msg, self.mav):
            self.send(reply)

    def use_signing_key(self, key: bytes | None) -> None:
        """Sign on this link and refuse unsigned or wrongly signed frames (None: signing off)."""
        self.codec.set_signing(None if key is None else Signing(key, self.link_id, self.replay))

    def _on_setup_signing(self, now: float, msg: mavlink2.MAVLink_message) -> None:
        if not self._for_us(msg.target_system, msg.target_component, allow_broadcast=False):
            return
        key = bytes(msg.secret_key)
        if len(key) != KEY_LEN:
            self._reject("bad_field", f"SETUP_SIGNING: key of {len(key)} bytes")
            return
        # With a key in force, this frame was accepted only because it was signed with that key.
        if not any(key):
            log.warning("SETUP_SIGNING: all-zero key, signing disabled")
            self._on_signing_key(None)
        else:
            log.info("SETUP_SIGNING: key provisioned, signing now required on every link")
            self.replay.timestamp = max(self.replay.timestamp, msg.initial_timestamp)
            self._on_signing_key(key)

    # --- writer ---------------------------------------------------------------------------------
    def send_fixed_rate(self, now: float, early_s: float, batch: "TelemetryBatch") -> None:
        """This link's streams of `batch`'s kinds due by `now + early_s`: taken by the batch (encoded with the
        other vehicles'), or, on a signing link, encoded here; before everything else this wake sends. Not in a
        wake whose HEARTBEAT is due: that wake sends in the scheduler's order, the HEARTBEAT first (a ground station
        locks onto a vehicle's address at its first HEARTBEAT: a position before it is not the vehicle's yet)."""
        if self.streams.is_due(mavlink2.MAVLINK_MSG_ID_HEARTBEAT, now, early_s):
            return
        for msg_id in self.streams.due(now, early_s, among=batch.kinds):
            if self.identity.position_estimate or msg_id not in POSITION_STREAMS:
                if batch.takes(msg_id, self):
                    batch.take(msg_id, self, self.snapshot())
                else:
                    self.send(ENCODERS[msg_id](self.mav, self.snapshot(), self.identity))

    def send_due(self, now: float, early_s: float = 0.0, texts: tuple[tuple[int, str], ...] = (),
                 reached: tuple[int, ...] = ()) -> None:
        """Streams whose deadline has passed, the STATUSTEXTs the vehicle has to say and the mission items it
        reached (on every link), and this link's pending protocol traffic (a parameter list, re-requests)."""
        for severity, text in (*texts, *self.mission.outbox):
            self.send(self.mav.statustext_encode(severity=severity, text=text.encode()[:STATUSTEXT_LEN]))
        self.mission.outbox.clear()
        for seq in reached:
            self.send(self.mav.mission_item_reached_encode(seq=seq))
        if reached:
            self._send_now(mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT)  # PX4 sends it at once on a change
        for msg in (*self.param_link.due(self.mav), *self.mission.tick(now, self.fsm.behaviour.mission_retry_s, self.mav),
                    *self.logs.due(self.mav)):
            self.send(msg)
        due = self.streams.due(now, early_s)
        if due:
            snap = self.snapshot()
            for msg_id in due:
                if self.identity.position_estimate or msg_id not in POSITION_STREAMS:
                    self.send(ENCODERS[msg_id](self.mav, snap, self.identity))

    def _send_now(self, msg_id: int) -> None:
        if self.identity.position_estimate or msg_id not in POSITION_STREAMS:
            self.send(ENCODERS[msg_id](self.mav, self.snapshot(), self.identity))

    def close(self) -> None:
        self.transport.close()


def _name(enum: dict, value: int) -> str:
    entry = enum.get(value)
    return entry.name if entry is not None else str(value)
