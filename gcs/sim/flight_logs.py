"""The flight log of every vehicle `gcs sim` flew (`vehicle_<id>.ulg`, PX4's ULog), written by the same writer as
`simvehicle`'s (`gcs.mavlink.flight_log`) from the true state the engine recorded at each control tick, so a
user's analysis script reads a simulated run, a `gcs up` run and a real PX4 flight alike. The sim's vehicles
fly in OFFBOARD, armed, from t = 0; they log the parameters the scenario gives them (MAV_SYS_ID, MPC_THR_HOVER)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gcs.control.frames import enu_offset_to_geodetic
from gcs.mavlink.flight_log import FlightLogWriter, LoggedPose, LogIdentity, SampleGrid
from gcs.mavlink.px4 import SIMULATED_BATTERY_CELLS, SIMULATED_CELL_MV, Px4Mode
from gcs.runtime import source_revision
from gcs.scenario.model import Scenario

from .engine import SIM_EPOCH, SimResult


@dataclass(frozen=True, kw_only=True)
class WrittenFlightLogs:
    problems: list[str]  # the problems met (a full disk), one line each
    poses: dict[int, LoggedPose]  # by agent id: the pose each log holds (its file written whole)


def write_flight_logs(scenario: Scenario, result: SimResult, run_dir: Path) -> WrittenFlightLogs:
    """One ULog per vehicle."""
    h = scenario.home
    grid = SampleGrid.of(result.t)
    problems, poses = [], {}
    spawns = scenario.spawns  # built on each read: once here, not once per vehicle
    for i, a in enumerate(scenario.agents):
        ep = scenario.endpoints(a.id)
        spawn = spawns[i]
        writer = FlightLogWriter(run_dir, LogIdentity(
            vehicle_id=a.id, system_id=ep.system_id, component_id=ep.component_id,
            origin=enu_offset_to_geodetic(spawn, h.lat_deg, h.lon_deg, h.alt_m),
            parameters=[("MAV_SYS_ID", ep.system_id, True), ("MPC_THR_HOVER", a.vehicle.model.hover_thrust, False)],
            boot_wall_s=SIM_EPOCH, software_revision=source_revision(), hardware="SWARMLINK_GCS_SIM"),
            boot_s=0.0)
        try:
            pose = writer.series(grid, p_enu=result.body_p[:, i] - spawn, v_enu=result.body_v[:, i],
                                 eta=result.eta[:, i], omega_flu=result.body_omega[:, i], eta_d=result.eta_held[:, i],
                                 thrust=result.thrust_held[:, i], mode=Px4Mode.OFFBOARD,
                                 battery_v=SIMULATED_BATTERY_CELLS * SIMULATED_CELL_MV / 1000.0,
                                 cells=SIMULATED_BATTERY_CELLS)
        finally:
            writer.close()
        if writer.problem:
            problems.append(writer.problem)
        elif pose is not None:
            poses[a.id] = pose
    return WrittenFlightLogs(problems=problems, poses=poses)
