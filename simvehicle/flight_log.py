"""What the vehicle puts in its flight log (`gcs.mavlink.flight_log`, PX4's ULog) each wake: the true state of
its body (this vehicle has no estimator: its local position is the truth), the attitude setpoint it holds,
its status and battery, the commands it handled with their ACKs, its parameter changes and its STATUSTEXTs."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs.control.quadrotor import QuadrotorParams, RigidBodyState
from gcs.mavlink.flight_log import FlightLogWriter, LogIdentity, flight_log_path
from gcs.runtime import source_revision

from .param_table import INT32
from .server import VehicleContext
from .autopilot import InnerCommand
from .state import FlightState
from .telemetry import BATTERY_CELL_MV, BATTERY_CELLS, Identity


def vehicle_logs(run_dir: Path | None, vehicle_id: int) -> list[Path]:
    """This vehicle's ULogs in `run_dir`, in the order it wrote them (vehicle_<id>.ulg, .2.ulg, ...)."""
    if run_dir is None:
        return []
    out, boot = [], 1
    while (path := flight_log_path(run_dir, vehicle_id, boot)).exists():
        out.append(path)
        boot += 1
    return out


def status_key(fsm: FlightState) -> tuple:
    """What vehicle_status reports that can change between two of its samples."""
    return fsm.armed, fsm.mode, fsm.took_off, fsm.failsafe, fsm.gcs_lost


class VehicleFlightLog:
    def __init__(self, run_dir: Path, *, vehicle_id: int, identity: Identity, parameters: list, boot_s: float,
                 boot_wall_s: float) -> None:
        ep = identity.endpoints
        self.writer = FlightLogWriter(run_dir, LogIdentity(
            vehicle_id=vehicle_id, system_id=ep.system_id, component_id=ep.component_id,
            origin=(identity.home_lat_deg, identity.home_lon_deg, identity.home_alt_m),
            parameters=[(name, value, ptype == INT32) for name, value, ptype, _ in parameters],
            boot_wall_s=boot_wall_s, software_revision=source_revision()), boot_s=boot_s)
        self._status_key: tuple | None = None
        self._values: dict | None = None

    def due(self, now: float, context: VehicleContext, texts: tuple, fsm: FlightState) -> bool:
        """Whether this wake logs anything (most wakes do not: the fastest topic is every 20 ms)."""
        return (now >= self.writer.next_due or bool(texts) or bool(context.journal)
                or status_key(fsm) != self._status_key or context.params.values is not self._values)

    def record(self, now: float, *, body: RigidBodyState, spawn: np.ndarray, command: InnerCommand,
               model: QuadrotorParams, fsm: FlightState, context: VehicleContext,
               texts: tuple[tuple[int, str], ...]) -> None:
        """This wake: the commands the servers journalled, the texts sent, the samples due, any parameter change."""
        w = self.writer
        for record in context.journal:
            w.command(record)
        for severity, text in texts:
            w.text(now, severity, text)
        w.body(now, p_enu=body.p - spawn, v_enu=body.v, eta=body.eta, omega_flu=body.omega)
        w.setpoint(now, eta_d=command.eta_sp_rad, thrust=command.thrust_normalised(model))
        key = status_key(fsm)
        if key != self._status_key or w.status_due(now):  # vehicle_status: on a change and at its floor rate
            w.status(now, armed=fsm.armed, took_off=fsm.took_off, mode=fsm.mode, failsafe=fsm.failsafe,
                     gcs_lost=fsm.gcs_lost)
        self._status_key, self._values = key, context.params.values
        w.battery(now, voltage_v=BATTERY_CELLS * BATTERY_CELL_MV / 1000.0, cells=BATTERY_CELLS, remaining=1.0)
        w.parameters(context.params.values)
        w.flush_due(now)

    def close(self) -> None:
        self.writer.close()
