"""A vehicle's flight log as PX4's logger writes one (`vehicle_<id>.ulg`): the topics of `ulog_topics` at PX4's
default logging intervals, fed plain values in Swarmlink's frames (ENU about the local origin, FLU body: the
conversion to PX4's NED/FRD happens here, at the edge). One writer for every vehicle Swarmlink simulates:
`simvehicle` feeds it each wake, `gcs sim` each control tick.

Written incrementally: samples are buffered and written behind a sync marker at most FLUSH_EVERY_S apart, so a
writer killed mid-flight leaves a log readable up to then. A write error (a full disk) stops the log with one
line and sets `problem`; whoever feeds it carries on."""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Sequence

import numpy as np

from gcs.control.frames import enu_to_ned, euler_enu_to_ned, euler_to_quat, flu_to_frd, quat_enu_flu_to_ned_frd

from . import ulog
from .px4 import SIMULATED_PX4_VERSION, Px4Mode, mavlink2, release_number
from .ulog_topics import (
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
)

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 0.1
DUE_TOLERANCE_S = 1e-6  # a sample due at t is taken at t - this (ticks on a float grid land a hair early)
STATUS_FLOOR_S = 0.5  # vehicle_status: on every change and at least this often (as PX4's commander publishes)
BOOT_WALL_INFO = "swarmlink_boot_unix_us"  # an info key of our own: the Unix time (us) of timestamp 0
NO_RESET = (0.0, 0.0, 0.0, 0.0)
ZERO3 = (0.0, 0.0, 0.0)
MSG_ID = {t.topic.name: i for i, t in enumerate(FLIGHT_LOG_TOPICS)}
DATA_HEADER = {t.topic.name: t.topic.data_header(MSG_ID[t.topic.name]) for t in FLIGHT_LOG_TOPICS}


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
class LogIdentity:
    """Who the log is of: its ids, the local frame's origin (lat, lon deg; altitude AMSL m) and its parameters
    at start as (name, value, is_integer)."""

    vehicle_id: int
    system_id: int
    component_id: int
    origin: tuple[float, float, float]
    parameters: Sequence[tuple[str, float, bool]]
    boot_wall_s: float  # the wall clock (Unix s) at timestamp 0: how a reader lines the log up with the run
    software_revision: str = ""  # the writer's git commit (40 hex digits), ULog's ver_sw
    hardware: str = "SWARMLINK_SIM"

    @property
    def boot_wall_us(self) -> int:
        """`boot_wall_s` as the log holds it (`BOOT_WALL_INFO`): whole microseconds."""
        return int(round(self.boot_wall_s * 1e6))

    @property
    def status_system_id(self) -> int:
        """vehicle_status.system_id (uint8, as PX4's): the MAVLink system id; 0 for a vehicle of `gcs sim` beyond
        255, which has none (its file name and MAV_SYS_ID keep its id)."""
        return self.system_id if 0 < self.system_id <= 255 else 0


@dataclass(frozen=True, kw_only=True)
class CommandRecord:
    """A command the vehicle handled, and its ACK."""

    t_s: float
    command: int
    params: tuple[float, ...]  # param1..7 as received (COMMAND_INT: x, y as floats)
    source_system: int
    source_component: int
    target_system: int
    target_component: int
    result: int


def next_due(due: float, now: float, interval_s: float) -> float:
    """When a topic logged every `interval_s`, taken at `now` (it was due at `due`), is due next: on its grid
    (due + interval), so that topics whose intervals divide each other's fall on the same wakes; a writer that
    fell a whole interval behind starts a new grid at `now`."""
    nxt = due + interval_s
    return nxt if nxt > now else now + interval_s


def due_indices(t: np.ndarray, interval_s: float) -> np.ndarray:
    """The samples of times `t` (increasing) a topic logged every `interval_s` takes: the first, then each one
    due by `next_due` (as `FlightLogWriter` takes them one by one)."""
    out, due = [], -math.inf
    for k, now in enumerate(t.tolist()):
        if now >= due - DUE_TOLERANCE_S:
            out.append(k)
            due = next_due(due, now, interval_s)
    return np.array(out, dtype=int)


@dataclass(frozen=True, kw_only=True)
class LoggedPose:
    """What a flight log holds of its vehicle's pose, as a reader of the file gets it back (each field in its logged
    type): vehicle_local_position's timestamps (us since boot) and NED position, vehicle_attitude's timestamps and
    NED/FRD quaternion (w, x, y, z), and the Unix time (us) of timestamp 0 (the `BOOT_WALL_INFO` of the file)."""

    boot_wall_us: int
    position_us: np.ndarray  # (K,) uint64
    position_ned_m: np.ndarray  # (K, 3) float32
    attitude_us: np.ndarray  # (L,) uint64
    q_ned_frd: np.ndarray  # (L, 4) float32


@dataclass(frozen=True)
class SampleGrid:
    """Which of a series' samples each topic takes, computed once for every vehicle of a run (`series`)."""

    t: np.ndarray
    picks: dict[str, np.ndarray]

    @classmethod
    def of(cls, t: np.ndarray) -> "SampleGrid":
        topics = (VEHICLE_LOCAL_POSITION, VEHICLE_ATTITUDE, VEHICLE_ANGULAR_VELOCITY, VEHICLE_ATTITUDE_SETPOINT,
                  BATTERY_STATUS)
        return cls(t, {lt.topic.name: due_indices(t, lt.interval_s) for lt in topics}
                   | {VEHICLE_STATUS.topic.name: due_indices(t, STATUS_FLOOR_S)})


class FlightLogWriter:
    def __init__(self, run_dir: Path, ident: LogIdentity, *, boot_s: float) -> None:
        self.ident, self._boot_s = ident, boot_s
        self.path, file = open_new_log(run_dir, ident.vehicle_id)
        self._file: BinaryIO | None = file
        self._buffer = bytearray()
        self._due = {t.topic.name: -math.inf for t in FLIGHT_LOG_TOPICS if t.interval_s > 0}  # the rate-limited
        self._flush_due = math.inf  # the next flush; on the samples' grid from the first of them
        self._status: tuple | None = None
        self._status_due = -math.inf
        self._params = {name: value for name, value, _ in ident.parameters}
        self._int_params = {name for name, _, is_int in ident.parameters if is_int}
        self._armed_us: int | None = None  # when it armed (None: disarmed), took off, entered its mode
        self._takeoff_us: int | None = None
        self._mode_us = 0
        self._mode: Px4Mode | None = None
        self.problem: str | None = None
        self.samples = 0
        self.next_due = -math.inf  # the next rate-limited sample, status floor or flush (see flush_due)
        b = bytearray(ulog.header(0))
        b += ulog.info("sys_name", "PX4")
        b += ulog.info("ver_hw", ident.hardware)
        b += ulog.info("ver_sw", ident.software_revision or "0" * 40)  # Swarmlink's commit, not PX4's
        b += ulog.info("ver_sw_release", release_number(*SIMULATED_PX4_VERSION), "uint32_t")
        b += ulog.info("sys_os_name", "Linux")
        b += ulog.info("sys_toolchain", "CPython")
        b += ulog.info("sys_uuid", f"swarmlink-vehicle-{ident.vehicle_id}")
        b += ulog.info("time_ref_utc", 0)
        b += ulog.info(BOOT_WALL_INFO, ident.boot_wall_us, "uint64_t")
        for name, value, is_int in ident.parameters:
            b += ulog.parameter(name, value, is_int)
        for t in FLIGHT_LOG_TOPICS:
            b += ulog.format_message(t.topic)
        for t in FLIGHT_LOG_TOPICS:
            b += ulog.subscription(t.topic, MSG_ID[t.topic.name])
        self._buffer += b
        self._flush()

    @property
    def open(self) -> bool:
        return self._file is not None

    def _update_next_due(self) -> None:
        self.next_due = min(min(self._due.values()), self._status_due, self._flush_due) - DUE_TOLERANCE_S

    def _us(self, t_s: float) -> int:
        return max(0, int(round((t_s - self._boot_s) * 1e6)))

    def _due_now(self, lt: LoggedTopic, now: float) -> bool:
        if now < self._due[lt.topic.name] - DUE_TOLERANCE_S:
            return False
        name = lt.topic.name
        self._due[name] = next_due(self._due[name], now, lt.interval_s)
        return True

    def _add(self, lt: LoggedTopic, values: tuple) -> None:
        """One sample: the bytes of `ulog.data`, its header made once per topic."""
        self._buffer += DATA_HEADER[lt.topic.name]
        self._buffer += lt.topic.pack(values)
        self.samples += 1

    # -- what is logged --------------------------------------------------------------------------
    def body(self, now: float, *, p_enu: np.ndarray, v_enu: np.ndarray, eta: np.ndarray,
             omega_flu: np.ndarray) -> None:
        """The true state of the body (ENU about the local origin, ZYX attitude, FLU body rates), as the topics
        that are due take it."""
        if self._file is None:
            return
        t = self._us(now)
        if self._due_now(VEHICLE_LOCAL_POSITION, now):
            p, v = enu_to_ned(p_enu).tolist(), enu_to_ned(v_enu).tolist()
            lat, lon, alt = self.ident.origin
            self._add(VEHICLE_LOCAL_POSITION, (
                t, t, 0, lat, lon, *p, *v, v[2], 0.0, 0.0, 0.0, float(euler_enu_to_ned(eta)[2]), alt, -p[2],
                0.0, 0.0, 0.0, 0.0, True, True, True, True, True, True, True))
        if self._due_now(VEHICLE_ATTITUDE, now):
            self._add(VEHICLE_ATTITUDE, (t, t, quat_enu_flu_to_ned_frd(euler_to_quat(eta)).tolist(), NO_RESET, 0))
        if self._due_now(VEHICLE_ANGULAR_VELOCITY, now):
            self._add(VEHICLE_ANGULAR_VELOCITY, (t, t, flu_to_frd(omega_flu).tolist(), ZERO3))

    def setpoint(self, now: float, *, eta_d: np.ndarray, thrust: float) -> None:
        """The attitude setpoint the vehicle holds (ZYX, ENU/FLU) and its normalised thrust."""
        if self._file is not None and self._due_now(VEHICLE_ATTITUDE_SETPOINT, now):
            q_d = quat_enu_flu_to_ned_frd(euler_to_quat(eta_d)).tolist()
            self._add(VEHICLE_ATTITUDE_SETPOINT, (self._us(now), 0.0, q_d, (0.0, 0.0, -float(thrust))))

    def status_due(self, now: float) -> bool:
        """Whether vehicle_status is due by its floor rate even without a change."""
        return now >= self._status_due - DUE_TOLERANCE_S

    def status(self, now: float, *, armed: bool, took_off: bool, mode: Px4Mode, failsafe: bool,
               gcs_lost: bool) -> None:
        """vehicle_status, on every change and at least every STATUS_FLOOR_S."""
        if self._file is None:
            return
        t = self._us(now)
        if armed and self._armed_us is None:
            self._armed_us = t
        elif not armed:
            self._armed_us = self._takeoff_us = None
        if took_off and self._takeoff_us is None:
            self._takeoff_us = t
        if mode is not self._mode:
            self._mode, self._mode_us = mode, t
        ident = self.ident
        status = (self._armed_us or 0, self._takeoff_us or 0, self._mode_us,
                  ARMING_STATE_ARMED if armed else ARMING_STATE_DISARMED, NAV_STATE.get(mode, 0),
                  VEHICLE_TYPE_ROTARY_WING, mavlink2.MAV_TYPE_QUADROTOR, ident.status_system_id, ident.component_id,
                  bool(failsafe), bool(gcs_lost))
        floor = self.status_due(now)
        if status != self._status or floor:
            self._status = status
            if floor:  # the floor keeps its grid; a change in between is logged when it happens
                self._status_due = next_due(self._status_due, now, STATUS_FLOOR_S)
            self._add(VEHICLE_STATUS, (t, *status))

    def battery(self, now: float, *, voltage_v: float, cells: int, remaining: float) -> None:
        if self._file is not None and self._due_now(BATTERY_STATUS, now):
            self._add(BATTERY_STATUS, (self._us(now), voltage_v, -1.0, -1.0, remaining, cells, 0, True))

    def parameters(self, values: dict[str, float]) -> None:
        """The parameters now: every one that changed since the last call is logged."""
        if self._file is None or values is self._params:
            return
        for name, value in values.items():
            if self._params.get(name) != value:
                self._buffer += ulog.parameter(name, value, name in self._int_params)
        self._params = values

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

    def series(self, grid: SampleGrid, *, p_enu: np.ndarray, v_enu: np.ndarray, eta: np.ndarray,
               omega_flu: np.ndarray, eta_d: np.ndarray, thrust: np.ndarray, mode: Px4Mode, battery_v: float,
               cells: int) -> LoggedPose | None:
        """A whole flight at once ((T, 3) and (T,) arrays on `grid.t`), armed in `mode` throughout: the samples
        `body`, `setpoint`, `status` and `battery` would take one by one, as blocks (the same bytes per topic).
        Returns the pose it logged, as a reader of the file gets it back (None: no file, or its write failed)."""
        if self._file is None:
            return None
        us = np.maximum(0, np.round((grid.t - self._boot_s) * 1e6)).astype(np.int64)

        def block(lt: LoggedTopic, columns: dict) -> np.ndarray:
            k = grid.picks[lt.topic.name]
            cols = {name: (value[k] if isinstance(value, np.ndarray) and value.ndim >= 1 and len(value) == len(us)
                           else value) for name, value in columns.items()}
            rows = ulog.data_rows(MSG_ID[lt.topic.name], lt.topic, cols, len(k))
            self._buffer += rows.tobytes()
            self.samples += len(k)
            return rows

        p, v = enu_to_ned(p_enu), enu_to_ned(v_enu)
        lat, lon, alt = self.ident.origin
        valid = {f: True for f in ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "xy_global", "z_global",
                                   "dist_bottom_valid")}
        position = block(VEHICLE_LOCAL_POSITION, {
            "timestamp": us, "timestamp_sample": us, "ref_lat": lat, "ref_lon": lon, "x": p[:, 0], "y": p[:, 1],
            "z": p[:, 2], "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2], "z_deriv": v[:, 2],
            "heading": euler_enu_to_ned(eta)[:, 2], "ref_alt": alt, "dist_bottom": -p[:, 2], **valid})
        attitude = block(VEHICLE_ATTITUDE, {"timestamp": us, "timestamp_sample": us,
                                            "q": quat_enu_flu_to_ned_frd(euler_to_quat(eta))})
        block(VEHICLE_ANGULAR_VELOCITY, {"timestamp": us, "timestamp_sample": us, "xyz": flu_to_frd(omega_flu)})
        thrust_body = np.zeros((len(us), 3))
        thrust_body[:, 2] = -thrust
        block(VEHICLE_ATTITUDE_SETPOINT, {"timestamp": us, "q_d": quat_enu_flu_to_ned_frd(euler_to_quat(eta_d)),
                                          "thrust_body": thrust_body})
        ident = self.ident
        block(VEHICLE_STATUS, {"timestamp": us, "armed_time": 0, "takeoff_time": 0, "nav_state_timestamp": 0,
                               "arming_state": ARMING_STATE_ARMED, "nav_state": NAV_STATE.get(mode, 0),
                               "vehicle_type": VEHICLE_TYPE_ROTARY_WING, "system_type": mavlink2.MAV_TYPE_QUADROTOR,
                               "system_id": ident.status_system_id, "component_id": ident.component_id})
        block(BATTERY_STATUS, {"timestamp": us, "voltage_v": battery_v, "current_a": -1.0, "discharged_mah": -1.0,
                               "remaining": 1.0, "cell_count": cells, "connected": True})
        self.flush()
        if self._file is None:  # the write failed (a full disk): the file does not hold these samples
            return None
        return LoggedPose(boot_wall_us=ident.boot_wall_us, position_us=position["timestamp"],
                          position_ned_m=np.column_stack([position["x"], position["y"], position["z"]]),
                          attitude_us=attitude["timestamp"], q_ned_frd=attitude["q"])

    # -- the file -------------------------------------------------------------------------------
    def flush_due(self, now: float) -> None:
        """Write what is buffered, behind a sync marker, if FLUSH_EVERY_S has passed since the last write; and
        say when the writer is next due (`next_due`: a caller may skip the wakes before it)."""
        if math.isinf(self._flush_due):
            self._flush_due = now + FLUSH_EVERY_S  # the flushes' grid starts with the first samples', sharing wakes
        elif now >= self._flush_due - DUE_TOLERANCE_S:
            self._flush_due = next_due(self._flush_due, now, FLUSH_EVERY_S)
            self.flush()
        self._update_next_due()

    def flush(self) -> None:
        if self._file is not None and self._buffer:
            self._buffer += ulog.sync()
            self._flush()

    def _flush(self) -> None:
        if self._file is None or not self._buffer:
            return
        try:
            self._file.write(self._buffer)
            self._file.flush()
        except OSError as exc:
            self.problem = f"{self.path}: {exc.strerror or exc}"
            log.error("the flight log stops: %s", self.problem)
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
        self.flush()
        self._close_quietly()
