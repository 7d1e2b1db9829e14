"""The vehicle's flight log, `vehicle_<id>.ulg`, as PX4's logger writes one: the true state of the body (this
vehicle has no estimator: its local position is the truth) at PX4's default logging intervals, the attitude
setpoint it received, its status, battery, every command and its ACK, the parameters at start and their
changes, and every STATUSTEXT. Written incrementally: what a wake logs is buffered and written, behind a sync
marker, at most FLUSH_EVERY_S later, so a vehicle killed mid-flight leaves a log readable up to then. A write
error (a full disk) stops the log with one line; the vehicle flies on."""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from gcs.control.frames import enu_to_ned, euler_enu_to_ned, euler_to_quat, flu_to_frd, quat_enu_flu_to_ned_frd
from gcs.mavlink import ulog
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.ulog_topics import (
    ARMING_STATE_ARMED,
    ARMING_STATE_DISARMED,
    BATTERY_STATUS,
    FLIGHT_LOG_TOPICS,
    NAV_STATE,
    VEHICLE_ANGULAR_VELOCITY,
    VEHICLE_ATTITUDE,
    VEHICLE_ATTITUDE_SETPOINT,
    VEHICLE_COMMAND,
    VEHICLE_COMMAND_ACK,
    VEHICLE_LOCAL_POSITION,
    VEHICLE_STATUS,
    VEHICLE_TYPE_ROTARY_WING,
    LoggedTopic,
    release_number,
)

from .param_table import INT32
from .snapshot import BodyView
from .telemetry import BATTERY_CELL_MV, BATTERY_CELLS, FLIGHT_SW_VERSION

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 0.1
STATUS_FLOOR_S = 0.5  # vehicle_status: on every change and at least this often (as PX4's commander publishes)
MSG_ID = {t.topic.name: i for i, t in enumerate(FLIGHT_LOG_TOPICS)}


def flight_log_path(run_dir: Path, vehicle_id: int, boot: int = 1) -> Path:
    """`vehicle_<id>.ulg`; a vehicle started again in the same run directory writes `vehicle_<id>.<boot>.ulg`."""
    return run_dir / (f"vehicle_{vehicle_id}.ulg" if boot == 1 else f"vehicle_{vehicle_id}.{boot}.ulg")


def open_new_log(run_dir: Path, vehicle_id: int) -> tuple[Path, BinaryIO]:
    """The first free flight log path of this vehicle, opened (never appended to: a ULog has one header)."""
    boot = 1
    while True:
        path = flight_log_path(run_dir, vehicle_id, boot)
        try:
            return path, open(path, "xb")  # noqa: SIM115 (kept open for the flight)
        except FileExistsError:
            boot += 1


@dataclass(frozen=True, kw_only=True)
class CommandRecord:
    """A command the vehicle handled, and its ACK (journalled by the MAVLink server)."""

    t_s: float
    command: int
    params: tuple[float, ...]  # param1..7 as received (COMMAND_INT: x, y as floats)
    source_system: int
    source_component: int
    target_system: int
    target_component: int
    result: int


class FlightLog:
    def __init__(self, run_dir: Path, *, vehicle_id: int, boot_s: float, wall0: float, system_id: int,
                 component_id: int,
                 origin: tuple[float, float, float], parameters: list[tuple[str, float, int, float]]) -> None:
        """`origin`: the local frame's origin (the spawn point) as lat, lon (deg) and altitude AMSL (m)."""
        self._boot_s, self.system_id, self.component_id, self._origin = boot_s, system_id, component_id, origin
        self.path, file = open_new_log(run_dir, vehicle_id)
        self._file: BinaryIO | None = file
        self._buffer = bytearray()
        self._due = {t.topic.name: -math.inf for t in FLIGHT_LOG_TOPICS}
        self._flushed_at = boot_s
        self._status: tuple | None = None
        self._status_due = -math.inf
        self._params = {name: value for name, value, _, _ in parameters}
        self._int_params = {name for name, _, ptype, _ in parameters if ptype == INT32}
        self._armed_us = self._takeoff_us = self._nav_us = 0
        self._mode = None
        self.problem: str | None = None
        self.samples = 0
        major, minor, patch = FLIGHT_SW_VERSION
        b = bytearray(ulog.header(self._us(boot_s)))
        b += ulog.info("sys_name", "PX4")
        b += ulog.info("ver_hw", "SWARMLINK_SIM")
        b += ulog.info("ver_sw", "0" * 40)  # no PX4 git hash: this is not PX4's code
        b += ulog.info("ver_sw_release", release_number(major, minor, patch), "uint32_t")
        b += ulog.info("sys_os_name", "Linux")
        b += ulog.info("sys_toolchain", "CPython")
        b += ulog.info("sys_uuid", f"swarmlink-vehicle-{system_id}")
        b += ulog.info("time_ref_utc", 0)
        b += ulog.info("sys_mcu", "simvehicle")
        b += ulog.info("swarmlink_boot_wall_s", f"{wall0:.6f}")  # wall clock at timestamp 0
        for name, value, ptype, _ in parameters:
            b += ulog.parameter(name, value, ptype == INT32)
        for t in FLIGHT_LOG_TOPICS:
            b += ulog.format_message(t.topic)
        for t in FLIGHT_LOG_TOPICS:
            b += ulog.subscription(t.topic, MSG_ID[t.topic.name])
        self._buffer += b
        self._flush()

    def _us(self, t_s: float) -> int:
        return max(0, int(round((t_s - self._boot_s) * 1e6)))

    def _due_now(self, lt: LoggedTopic, now: float) -> bool:
        if now < self._due[lt.topic.name]:
            return False
        self._due[lt.topic.name] = now + lt.interval_s
        return True

    def _add(self, lt: LoggedTopic, values: tuple) -> None:
        self._buffer += ulog.data(MSG_ID[lt.topic.name], lt.topic, values)
        self.samples += 1

    # -- what a wake logs ---------------------------------------------------------------------
    def record(self, now: float, view: BodyView, parameters: dict[str, float]) -> None:
        """This wake's samples of the topics that are due, and any parameter change."""
        if self._file is None:
            return
        t = self._us(now)
        body = view.body
        if self._due_now(VEHICLE_LOCAL_POSITION, now):
            p, v = enu_to_ned(body.p - view.spawn), enu_to_ned(body.v)
            lat, lon, alt = self._origin
            self._add(VEHICLE_LOCAL_POSITION, (
                t, t, 0, lat, lon, *(float(x) for x in p), *(float(x) for x in v), float(v[2]), 0.0, 0.0, 0.0,
                float(euler_enu_to_ned(body.eta)[2]), alt, float(-p[2]), 0.0, 0.0, 0.0, 0.0,
                True, True, True, True, True, True, True))
        if self._due_now(VEHICLE_ATTITUDE, now):
            q = quat_enu_flu_to_ned_frd(euler_to_quat(body.eta))
            self._add(VEHICLE_ATTITUDE, (t, t, [float(x) for x in q], [0.0, 0.0, 0.0, 0.0], 0))
        if self._due_now(VEHICLE_ANGULAR_VELOCITY, now):
            self._add(VEHICLE_ANGULAR_VELOCITY, (t, t, [float(x) for x in flu_to_frd(body.omega)], [0.0, 0.0, 0.0]))
        if self._due_now(VEHICLE_ATTITUDE_SETPOINT, now):
            q_d = quat_enu_flu_to_ned_frd(euler_to_quat(view.command.eta_sp_rad))
            thrust = float(view.command.thrust_normalised(view.model))
            self._add(VEHICLE_ATTITUDE_SETPOINT, (t, 0.0, [float(x) for x in q_d], [0.0, 0.0, -thrust]))
        self._log_status(now, t, view)
        if self._due_now(BATTERY_STATUS, now):
            self._add(BATTERY_STATUS, (t, BATTERY_CELLS * BATTERY_CELL_MV / 1000.0, -1.0, -1.0, 1.0,
                                       BATTERY_CELLS, 0, True))
        if parameters is not self._params:
            self._log_parameter_changes(parameters)
        if now - self._flushed_at >= FLUSH_EVERY_S:
            self._flushed_at = now
            self._buffer += ulog.sync()
            self._flush()

    def _log_status(self, now: float, t: int, view: BodyView) -> None:
        fsm = view.fsm
        if fsm.armed and not self._armed_us:
            self._armed_us = t
        elif not fsm.armed:
            self._armed_us = self._takeoff_us = 0
        if fsm.took_off and not self._takeoff_us:
            self._takeoff_us = t
        if fsm.mode is not self._mode:
            self._mode, self._nav_us = fsm.mode, t
        status = (self._armed_us, self._takeoff_us, self._nav_us,
                  ARMING_STATE_ARMED if fsm.armed else ARMING_STATE_DISARMED, NAV_STATE.get(fsm.mode, 0),
                  VEHICLE_TYPE_ROTARY_WING, mavlink2.MAV_TYPE_QUADROTOR, self.system_id, self.component_id,
                  bool(fsm.failsafe), bool(fsm.gcs_lost))
        if status != self._status or now >= self._status_due:
            self._status, self._status_due = status, now + STATUS_FLOOR_S
            self._add(VEHICLE_STATUS, (t, *status))

    def _log_parameter_changes(self, parameters: dict[str, float]) -> None:
        for name, value in parameters.items():
            if self._params.get(name) != value:
                self._buffer += ulog.parameter(name, value, name in self._int_params)
        self._params = parameters

    def command(self, rec: CommandRecord) -> None:
        if self._file is None:
            return
        t = self._us(rec.t_s)
        p = tuple(rec.params) + (0.0,) * (7 - len(rec.params))
        self._add(VEHICLE_COMMAND, (t, p[4], p[5], p[0], p[1], p[2], p[3], p[6], rec.command, rec.target_system,
                                    rec.target_component, rec.source_system, rec.source_component, 0, True))
        self._add(VEHICLE_COMMAND_ACK, (t, 0, rec.command, rec.result, 0, rec.source_system, rec.source_component,
                                        False))

    def text(self, now: float, severity: int, text: str) -> None:
        """A STATUSTEXT the vehicle sent, as PX4 logs its own messages."""
        if self._file is not None:
            self._buffer += ulog.logged_string(severity, self._us(now), text)

    # -- the file -------------------------------------------------------------------------------
    def _flush(self) -> None:
        if self._file is None or not self._buffer:
            return
        try:
            self._file.write(self._buffer)
            self._file.flush()
        except OSError as exc:
            self.problem = f"{self.path}: {exc.strerror or exc}"
            log.error("the flight log stops: %s (the vehicle flies on)", self.problem)
            self._close_quietly()
        self._buffer.clear()

    def _close_quietly(self) -> None:
        f, self._file = self._file, None
        try:
            if f is not None:
                f.close()
        except OSError:
            pass

    def close(self) -> None:
        if self._file is not None:
            self._buffer += ulog.sync()
            self._flush()
            self._close_quietly()
