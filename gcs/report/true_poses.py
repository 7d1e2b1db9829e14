"""The vehicles' own flight logs (`vehicle_<id>.ulg`, read with pyulog) on the run's time axis: each vehicle's true
pose, for run.mcap, and its true formation error beside the one its agent recorded (the agent's rows are its own view:
the state it was sent, noisy and late), for `gcs report`."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.control.formation import formation_error
from gcs.control.frames import ned_to_enu, quat_ned_frd_to_enu_flu
from gcs.mavlink.flight_log import BOOT_WALL_INFO, LoggedPose, flight_log_path
from gcs.scenario.model import Scenario

from .run_data import RunData, leader_path

log = logging.getLogger(__name__)


class TruePoses:
    """A vehicle's true pose over time from its flight log, ENU world, on the run's time axis (s since t0)."""

    def __init__(self, t_s: np.ndarray, p: np.ndarray, q_wxyz_t: np.ndarray, q_wxyz: np.ndarray) -> None:
        self.t_s, self.p, self.q_t, self.q = t_s, p, q_wxyz_t, q_wxyz

    @classmethod
    def read(cls, path: Path, spawn: np.ndarray, t0_wall: float) -> "TruePoses | None":
        try:
            import pyulog
            ulg = pyulog.ULog(str(path), ["vehicle_local_position", "vehicle_attitude"])
            boot_wall_us = int(ulg.msg_info_dict[BOOT_WALL_INFO])
            lp = ulg.get_dataset("vehicle_local_position").data
            att = ulg.get_dataset("vehicle_attitude").data
        except Exception as exc:  # noqa: BLE001 (pyulog's own ULogException too: a cut or empty log costs its poses)
            log.warning("%s: no true poses from it (%s: %s)", path, type(exc).__name__, exc)
            return None
        return cls.of_log(LoggedPose(
            boot_wall_us=boot_wall_us, position_us=lp["timestamp"],
            position_ned_m=np.column_stack([lp["x"], lp["y"], lp["z"]]), attitude_us=att["timestamp"],
            q_ned_frd=np.column_stack([att[f"q[{k}]"] for k in range(4)])), spawn, t0_wall)

    @classmethod
    def of_log(cls, logged: LoggedPose, spawn: np.ndarray, t0_wall: float) -> "TruePoses":
        """The poses a flight log holds (read back from its file, or as its writer logged them: `gcs sim` has them
        in memory), on the run's time axis and in ENU about the world origin."""
        to_run = logged.boot_wall_us / 1e6 - t0_wall
        p = ned_to_enu(np.asarray(logged.position_ned_m).astype(float)) + spawn
        q = quat_ned_frd_to_enu_flu(np.asarray(logged.q_ned_frd).astype(float))
        return cls(logged.position_us / 1e6 + to_run, p, logged.attitude_us / 1e6 + to_run, q)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The position interpolated between the logged samples, the attitude of the latest one; None outside
        the log."""
        if len(self.t_s) < 2 or not len(self.q_t) or t < self.t_s[0] or t > self.t_s[-1]:
            return None
        p = np.array([np.interp(t, self.t_s, self.p[:, k]) for k in range(3)])
        j = min(max(int(np.searchsorted(self.q_t, t, side="right")) - 1, 0), len(self.q_t) - 1)
        return p, self.q[j]


@dataclass(frozen=True, kw_only=True)
class TrueError:
    """One vehicle's formation error ||p_i - f_i - p0(t)|| (Def. 1) from its own log, over the steady window of
    summary.json (the second half of the time from the synchronised start to the agent's last engaged row)."""

    agent_id: int
    samples: int  # logged positions in the window
    steady_rms_m: float
    steady_max_m: float
    agent_steady_max_m: float | None  # the same figure from the agent's records (summary.json)


def true_errors(run: RunData, scenario: Scenario) -> list[TrueError]:
    """Every agent whose vehicle left a flight log in the run directory and flew engaged; the others are left out."""
    recorded = {a.get("id"): a.get("steady_max_m") for a in run.summary.get("agents", [])}
    out = []
    for a in run.agents:
        path = flight_log_path(run.run_dir, a.id)
        if not path.exists() or not np.any(a.engaged):
            continue
        poses = TruePoses.read(path, np.asarray(scenario.agent(a.id).spawn_m, dtype=float), run.t0_wall)
        if poses is None:
            continue
        t_last = float(a.t_s[a.engaged][-1])
        window = (poses.t_s >= 0.5 * t_last) & (poses.t_s <= t_last)
        if not np.any(window):
            continue
        err = formation_error(poses.p[window], a.offset_m, leader_path(scenario, poses.t_s[window]))
        out.append(TrueError(agent_id=a.id, samples=int(window.sum()), steady_rms_m=float(np.sqrt(np.mean(err ** 2))),
                             steady_max_m=float(err.max()), agent_steady_max_m=recorded.get(a.id)))
    return out


def true_error_lines(rows: list[TrueError]) -> list[str]:
    """report.md's table of them (empty without flight logs)."""
    if not rows:
        return []
    lines = ["| agent | logged samples | true steady rms (m) | true steady max (m) | steady max, agent's records (m) |",
             "|---|---|---|---|---|"]
    for r in rows:
        mine = "-" if r.agent_steady_max_m is None else f"{r.agent_steady_max_m:.3f}"
        lines.append(f"| {r.agent_id} | {r.samples} | {r.steady_rms_m:.3f} | {r.steady_max_m:.3f} | {mine} |")
    return lines
