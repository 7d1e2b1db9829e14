"""A run directory (`gcs sim` or `gcs up`) read into arrays for the figures.

Times are seconds since the synchronised start t0 = summary["t0_wall"]; p0(t) is the scenario's
leader trajectory at those times, so p_i - f_i - p0(t) is the formation error of Def. 1 (eq. 7).
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.control.formation import formation_error
from gcs.control.frames import wrap_angle
from gcs.errors import InputError
from gcs.scenario import Scenario, ScenarioError, load_scenario

from gcs.scenario.records import AgentTable
from gcs.scenario.run_records import RunRecords

log = logging.getLogger(__name__)

SUMMARY_FILE = "summary.json"
SCENARIO_FILE = "scenario.yaml"
META_FILE = "meta.json"  # written by `gcs up`: t0_wall and the --set overrides of the run
LEADER_PATH_SAMPLES = 400  # points on the leader's path drawn in the 3-D figure


class ReportError(InputError):
    """A run directory that cannot be reported on; the message says what is missing."""


@dataclass(frozen=True)
class AgentSeries:
    id: int
    offset_m: np.ndarray  # (3,) f_i
    t_s: np.ndarray  # (T,) since the synchronised start
    engaged: np.ndarray  # (T,) bool: formation control was flying this row
    p: np.ndarray  # (T, 3) world ENU
    p_hat: np.ndarray  # (T, 3) observer estimate of the agent's own slot, f_i + p0
    eta: np.ndarray  # (T, 3) roll, pitch, yaw (rad)
    eta_d: np.ndarray  # (T, 3) attitude reference (eq. 19)
    p0: np.ndarray  # (T, 3) leader position at t_s
    period_ms: np.ndarray  # (T,) control loop period, NaN where unknown
    state_age_ms: np.ndarray  # (T,) age of the vehicle state used by the tick

    @property
    def formation_error(self) -> np.ndarray:
        """(T, 3) p_i - f_i - p0(t)."""
        return self.p - self.offset_m - self.p0

    @property
    def attitude_error(self) -> np.ndarray:
        """(T, 3) eta_i - eta_d, wrapped to [-pi, pi)."""
        return wrap_angle(self.eta - self.eta_d)

    @property
    def observer_error(self) -> np.ndarray:
        """(T,) ||phat_i - f_i - p0(t)||."""
        return formation_error(self.p_hat, self.offset_m, self.p0)


@dataclass(frozen=True)
class RunData:
    name: str
    run_dir: Path
    summary: dict[str, Any]
    agents: tuple[AgentSeries, ...]
    missing_ids: tuple[int, ...]  # agents of the scenario without a CSV
    leader_t_s: np.ndarray  # (L,) dense times over the flight
    leader_p: np.ndarray  # (L, 3)
    nominal_period_ms: float  # 1000 / control rate
    has_start: bool  # False when the run never reached its synchronised start (t = 0 is then the first row)
    t0_wall: float  # the wall time of t = 0


def leader_path(scenario: Scenario, t_s: np.ndarray, known: dict[float, np.ndarray] | None = None) -> np.ndarray:
    """(T, 3) p0 at each time, sampling the trajectory once per distinct time (`known`: samples already taken, and
    where the new ones go: every agent of a gcs sim run ticks at the same times)."""
    uniq, inverse = np.unique(t_s, return_inverse=True)
    known = {} if known is None else known
    traj = scenario.leader.trajectory
    p0 = np.array([known[t] if t in known else known.setdefault(t, traj.sample(t)[0])
                   for t in uniq.tolist()]).reshape(-1, 3)
    return p0[inverse.reshape(-1)]


def _read_json(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ReportError(f"{path}: cannot read: {exc}") from exc


def load_scenario_of_run(run_dir: Path) -> Scenario:
    """The run's own scenario: its copy of the YAML plus the overrides `gcs up` recorded in meta.json."""
    path = run_dir / SCENARIO_FILE
    if not path.exists():
        raise ReportError(f"{run_dir}: no {SCENARIO_FILE} (was the run started from a file?)")
    meta = run_dir / META_FILE
    overrides = _read_json(meta).get("overrides", []) if meta.exists() else []
    try:
        return load_scenario(path, overrides)
    except ScenarioError as exc:
        raise ReportError(str(exc)) from exc


class LeaderPaths:
    """The leader's path at many agents' times: each distinct instant sampled once, and a time axis seen before
    (every agent of a gcs sim run ticks at the same times) answered with the path already built, read-only since
    the agents then share it."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self._samples: dict[float, np.ndarray] = {}
        self._paths: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # by hash of the times: (times, path)

    def at(self, t_s: np.ndarray) -> np.ndarray:
        seen = self._paths.setdefault(hash(t_s.tobytes()), [])
        for times, path in seen:
            if np.array_equal(times, t_s):
                return path
        path = leader_path(self.scenario, t_s, self._samples)
        path.setflags(write=False)
        seen.append((t_s, path))
        return path


def agent_series(scenario: Scenario, agent_id: int, data: AgentTable, t0_wall: float,
                 leader: LeaderPaths | None = None) -> AgentSeries:
    t_s = data.t_state - t0_wall
    return AgentSeries(
        id=agent_id,
        offset_m=np.array(scenario.agent(agent_id).offset_m, dtype=float),
        t_s=t_s,
        engaged=data.engaged,
        p=data.p,
        p_hat=data.p_hat,
        eta=data.eta,
        eta_d=data.eta_d,
        p0=(leader or LeaderPaths(scenario)).at(t_s),
        period_ms=data.period_ms,
        state_age_ms=data.state_age_ms,
    )


def load_run(run_dir: Path) -> RunData:
    run_dir = Path(run_dir)
    summary_path = run_dir / SUMMARY_FILE
    if not summary_path.exists():
        raise ReportError(f"{run_dir}: not a run directory (no {SUMMARY_FILE}); write one with `gcs sim` or `gcs up`")
    summary = _read_json(summary_path)
    scenario = load_scenario_of_run(run_dir)
    try:
        records = RunRecords(run_dir)
    except ValueError as exc:  # an agents.npz that does not load
        raise ReportError(f"{run_dir}: the records cannot be read: {exc}") from exc
    tables = {}
    for a in scenario.agents:
        if records.has(a.id):
            try:
                tables[a.id] = records.table(a.id)
            except ValueError as exc:
                log.warning("%s", exc)
    missing = tuple(a.id for a in scenario.agents if a.id not in tables)
    if missing:
        log.warning("%s: no records for agent(s) %s", run_dir, list(missing))
    t0_wall = summary.get("t0_wall")
    has_start = t0_wall is not None
    if not has_start:
        starts = [float(d.t_wall[0]) for d in tables.values() if len(d)]
        t0_wall = min(starts) if starts else 0.0
        log.warning("%s: the run has no synchronised start; times are from its first row", run_dir)
    leader = LeaderPaths(scenario)
    agents = tuple(agent_series(scenario, i, d, t0_wall, leader) for i, d in tables.items() if len(d))
    t_end = max((float(a.t_s[-1]) for a in agents), default=0.0)
    leader_t = np.linspace(0.0, max(t_end, 0.0), LEADER_PATH_SAMPLES)
    return RunData(
        name=scenario.name,
        run_dir=run_dir,
        summary=summary,
        agents=agents,
        missing_ids=missing,
        leader_t_s=leader_t,
        leader_p=leader_path(scenario, leader_t),
        nominal_period_ms=1000.0 / scenario.control.rate_hz,
        has_start=has_start,
        t0_wall=t0_wall,
    )
