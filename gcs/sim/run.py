"""Write a `gcs sim` result as the same run directory `gcs up` writes (records per agent, summary.json)."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.mavlink.flight_log import LoggedPose
from gcs.scenario.records import AgentTable
from gcs.scenario.run_records import write_run_records
from gcs.report.summary import summarise
from gcs.scenario.model import Scenario

from .engine import SIM_EPOCH, SimResult, simulate
from .flight_logs import write_flight_logs

FLYING = ("flying", "OFFBOARD")  # the sim's agents fly from t = 0, in OFFBOARD, armed and engaged


def agent_table(scenario: Scenario, result: SimResult, i: int) -> AgentTable:
    n_t = len(result.t)
    period_ms = float(np.diff(result.t).mean() * 1000.0) if n_t > 1 else float("nan")
    aid = scenario.agents[i].id
    t = result.t + SIM_EPOCH
    return AgentTable(
        t_wall=t, t_state=result.t_state[:, i] + SIM_EPOCH, phase=np.full(n_t, FLYING[0]), mode=np.full(n_t, FLYING[1]),
        armed=np.ones(n_t, dtype=bool), engaged=np.ones(n_t, dtype=bool),
        p=result.p[:, i], v=result.v[:, i], p_hat=result.p_hat[:, i], v_hat=result.v_hat[:, i],
        eta=result.eta[:, i], eta_d=result.eta_d[:, i], thrust=result.thrust[:, i],
        state_age_ms=(result.t - result.t_state[:, i]) * 1e3, period_ms=np.full(n_t, period_ms),
        n_neighbours_fresh=np.full(n_t, len(scenario.topology.in_neighbours(aid))),
        leader_fresh=np.full(n_t, scenario.topology.pin(aid) > 0))


def write_run_dir(scenario: Scenario, result: SimResult, run_dir: Path) -> None:
    period_ms = float(np.diff(result.t).mean() * 1000.0) if len(result.t) > 1 else float("nan")
    ages_ms = (result.t[:, None] - result.t_state) * 1e3
    age_p50, age_p99 = np.percentile(ages_ms, [50, 99], axis=0) if len(ages_ms) else np.full((2, scenario.n), np.nan)
    tables, facts = {}, {}
    for i, a in enumerate(scenario.agents):
        tables[a.id] = agent_table(scenario, result, i)
        facts[a.id] = {
            "id": a.id, "engaged_wall": SIM_EPOCH, "t0_wall": SIM_EPOCH, "final_phase": "done", "failure": None,
            "dropped_messages": 0, "stale_neighbour_events": 0, "skipped_ticks": 0, "loop_hz": 1000.0 / period_ms,
            "loop_period_p50_ms": period_ms, "loop_period_p99_ms": period_ms,
            "state_age_p50_ms": float(age_p50[i]), "state_age_p99_ms": float(age_p99[i])}
    write_run_records(run_dir, tables, facts)


@dataclass(frozen=True, kw_only=True)
class SimRun:
    summary: dict  # summary.json's content
    logged_poses: dict[int, LoggedPose]  # by agent id: the true pose its vehicle's flight log holds


def run_sim(scenario: Scenario, duration_s: float, run_dir: Path, config: str | None = None,
            overrides: tuple[str, ...] = ()) -> dict:
    """Fly the scenario and write its run directory; summary.json's content."""
    return fly_and_write(scenario, duration_s, run_dir, config, overrides).summary


def fly_and_write(scenario: Scenario, duration_s: float, run_dir: Path, config: str | None = None,
                  overrides: tuple[str, ...] = ()) -> SimRun:
    """`run_sim`, and the poses the flight logs hold (for run.mcap, without reading every log back)."""
    result = simulate(scenario, duration_s)
    write_run_dir(scenario, result, run_dir)
    logs = write_flight_logs(scenario, result, run_dir)
    if config is not None:  # the file as given plus the overrides, as `gcs up` records them
        (run_dir / "scenario.yaml").write_text(Path(config).read_text())
        (run_dir / "meta.json").write_text(json.dumps({"t0_wall": SIM_EPOCH, "config": config, "overrides": list(overrides)}))
    summary = summarise(scenario, run_dir, SIM_EPOCH, extra={
        "engine": "sim", "duration_s": duration_s, "links": scenario.links.as_dict(scenario.ids),
        "link_stats": result.link_stats, "run_dir": str(run_dir),
        **({"flight_log_problems": logs.problems} if logs.problems else {})})
    return SimRun(summary=summary, logged_poses=logs.poses)
