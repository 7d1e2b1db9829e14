"""summary.json from a run directory: settle times, steady formation error, observer error, loop figures.

Formation error (Def. 1, eq. 7): ||p_i - f_i - p0(t)||; observer error: ||phat_i - f_i - p0(t)||.
Settle time: time after OFFBOARD engaged from which the error stays below the threshold.
Steady figures: over the last half of the flight (synchronised start to the landing command).
"""
from __future__ import annotations

import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from gcs.control.formation import formation_error
from gcs.scenario.ids import id_text
from gcs.scenario.model import Scenario

from gcs.scenario.records import AgentTable
from gcs.scenario.run_records import RunRecords

SETTLE_THRESHOLDS_M = (0.1, 0.05)
REAL_TIME_MIN_SHARE = 0.98  # a loop slower than this share of the control rate: the machine did not keep up

log = logging.getLogger(__name__)


def behind_real_time(loop_hz: dict[int, float | None], rate_hz: float,
                     skipped: dict[int, int] | None = None) -> str | None:
    """What to tell the user when agents' loops ran below the control rate in real time (a machine too busy for
    the swarm), or None. An agent that never ticked (no rate, or 0) says nothing of the load and is left out.
    `skipped`: ticks each agent skipped, when known (the most among the slow ones is said)."""
    slow = {i: hz for i, hz in loop_hz.items() if hz is not None and 0 < hz < REAL_TIME_MIN_SHARE * rate_hz}
    if not slow:
        return None
    ids = sorted(slow)
    who = f"agent {ids[0]}" if len(ids) == 1 else f"{len(ids)} agents ({id_text(ids)})"
    lo, hi = (f"{math.floor(10 * x) / 10:.1f}" for x in (min(slow.values()), max(slow.values())))  # down: never 98.0
    most = max((skipped or {}).get(i, 0) for i in ids)
    skips = f", up to {most} ticks skipped" if most else ""
    return (f"NOT REAL TIME: {who} looped at {lo if lo == hi else f'{lo}-{hi}'} Hz of {rate_hz:g} Hz{skips}: this "
            f"machine did not keep up, so the figures depend on its load. Fly fewer agents per core, or add --lockstep "
            f"(a simulated clock).")


def _beyond(x: float, limit: float, decimals: int) -> str:
    """x (> limit) with enough decimals to read as beyond limit: a value just past a criterion never prints as
    equal to it or below it."""
    for d in range(decimals, 10):
        text = f"{x:.{d}f}"
        if float(text) > limit:
            return text
    return repr(x)


def settle_time(t: np.ndarray, err: np.ndarray, threshold: float) -> float | None:
    """First time from which err stays < threshold until the end; None if it ends above it."""
    if len(t) == 0 or err[-1] >= threshold:
        return None
    above = np.nonzero(err >= threshold)[0]
    return float(t[0]) if len(above) == 0 else float(t[above[-1] + 1])


def leader_positions(scenario: Scenario, t_rel: np.ndarray) -> np.ndarray:
    """p0 at each time; the agents of a run share their time grids, so each distinct grid is sampled once."""
    key = (id(scenario.leader.trajectory), t_rel.tobytes())
    if key not in _P0_CACHE:
        if len(_P0_CACHE) > P0_CACHE_SIZE:
            _P0_CACHE.clear()
        _P0_CACHE[key] = np.array([scenario.leader.trajectory.sample(float(t))[0] for t in t_rel]).reshape(-1, 3)
    return _P0_CACHE[key]


P0_CACHE_SIZE = 64
_P0_CACHE: dict[tuple[int, bytes], np.ndarray] = {}


def _field(threshold: float) -> str:
    return f"settle_time_{str(threshold).replace('.', 'p')}_s"


def agent_metrics(scenario: Scenario, agent_id: int, data: AgentTable, facts: dict[str, Any],
                  t0_wall: float | None) -> tuple[dict[str, Any], float | None]:
    """(summary row, settle time at the scenario's own threshold)."""
    spec = scenario.agent(agent_id)
    thresholds = sorted(set(SETTLE_THRESHOLDS_M) | {scenario.criteria.settle_threshold_m}, reverse=True)
    out: dict[str, Any] = {"id": agent_id, **{_field(t): None for t in SETTLE_THRESHOLDS_M},
                           "steady_rms_m": None, "steady_max_m": None, "observer_rms_m": None}
    settle: dict[float, float | None] = {t: None for t in thresholds}
    engaged = data.engaged
    eng_wall = facts.get("engaged_wall")
    if eng_wall is None and np.any(engaged):  # no facts (an agent killed in flight): its first engaged row
        eng_wall = float(data.t_wall[np.argmax(engaged)])
    if t0_wall is not None and eng_wall is not None and np.any(engaged):
        t = data.t_state[engaged]  # the error of the state each tick used, at the time it was sampled
        offset = np.asarray(spec.offset_m)
        err = formation_error(data.p[engaged], offset, leader_positions(scenario, t - t0_wall))
        # the estimate each tick used is for the tick's time
        obs = formation_error(data.p_hat[engaged], offset, leader_positions(scenario, data.t_wall[engaged] - t0_wall))
        settle = {thr: settle_time(t - eng_wall, err, thr) for thr in thresholds}
        out.update({_field(thr): settle[thr] for thr in SETTLE_THRESHOLDS_M})
        steady = t >= t0_wall + 0.5 * (t[-1] - t0_wall)
        if np.any(steady):
            out["steady_rms_m"] = float(np.sqrt(np.mean(err[steady] ** 2)))
            out["steady_max_m"] = float(np.max(err[steady]))
            out["observer_rms_m"] = float(np.sqrt(np.mean(obs[steady] ** 2)))
    for key in ("loop_hz", "loop_period_p99_ms", "state_age_p50_ms", "state_age_p99_ms", "rtt_p50_ms", "rtt_p99_ms",
                "telemetry_loss", "setpoint_loss", "prediction_horizon_p50_ms", "degraded_ticks", "outages",
                "dropped_messages", "stale_neighbour_events", "skipped_ticks", "warnings", "final_phase", "failure"):
        out[key] = facts.get(key)
    return out, settle[scenario.criteria.settle_threshold_m]


def check(scenario: Scenario, agent: dict[str, Any], settle: float | None) -> list[str]:
    """Reasons an agent fails the scenario's criteria (empty if it passes)."""
    cr = scenario.criteria
    reasons = []
    if settle is None or settle > cr.settle_by_s:
        when = "never settled" if settle is None else f"settle time {_beyond(settle, cr.settle_by_s, 2)} s"
        reasons.append(f"did not stay within {cr.settle_threshold_m} m from {cr.settle_by_s} s ({when})")
    steady = agent.get("steady_max_m")
    if steady is None:
        reasons.append("no steady-state figure (no samples in the flight's second half)")
    elif steady > cr.steady_max_m:
        reasons.append(f"steady max error {_beyond(steady, cr.steady_max_m, 3)} m exceeds {cr.steady_max_m} m")
    if agent.get("failure"):
        reasons.append(str(agent["failure"]))
    if agent.get("records_problem"):  # judged on the rows that exist, and failed: the record is not whole
        reasons.append(f"records incomplete: {agent['records_problem']}")
    return reasons


def summarise(scenario: Scenario, run_dir: Path, t0_wall: float | None, extra: dict[str, Any] | None = None,
              agent_ids: tuple[int, ...] | None = None, stopped: str | None = None) -> dict[str, Any]:
    """summary.json of the agents `agent_ids` (default: every agent). `stopped`: why the flight did not run its
    course (a stop, a refused gate, a lost vehicle): the run then fails whatever its figures."""
    agents, failures = [], {}
    records = RunRecords(run_dir)
    wanted = scenario.ids if agent_ids is None else agent_ids
    for spec in (scenario.agent(i) for i in wanted):
        if records.has(spec.id):
            try:
                table = records.table(spec.id)
            except ValueError as exc:  # an empty or unreadable CSV: this agent has no data, the others do
                table, why = None, f"records unreadable: {exc}"
            if table is not None:
                facts = records.facts(spec.id)
                row, settle = agent_metrics(scenario, spec.id, table, facts, t0_wall)
                problem = (facts.get("records") or {}).get("problem") or (
                    None if records.has_facts(spec.id) else f"no agent_{spec.id}.json: the agent did not finish "
                                                            "(killed?); judged on its rows")
                if problem:
                    row["records_problem"] = problem
            else:
                row, settle = {"id": spec.id, "failure": why}, None
        else:
            row, settle = {"id": spec.id, "failure": "no data recorded"}, None
        agents.append(row)
        reasons = check(scenario, row, settle)
        if reasons:
            failures[str(spec.id)] = reasons
    summary = {
        "scenario": scenario.name,
        "source": scenario.source,
        "t0_wall": t0_wall,
        "criteria": {"settle_threshold_m": scenario.criteria.settle_threshold_m,
                     "settle_by_s": scenario.criteria.settle_by_s, "steady_max_m": scenario.criteria.steady_max_m},
        "control_rate_hz": scenario.control.rate_hz,
        "agents": agents,
        "failures": failures,
        "passed": t0_wall is not None and not failures and stopped is None,
        "complete": stopped is None,
        "stopped": stopped,
        **(extra or {}),
    }
    try:
        (run_dir / "summary.json").write_text(json.dumps(_clean(summary), indent=2))
    except OSError as exc:  # a full disk: the verdict is still printed
        log.error("%s: summary.json could not be written: %s", run_dir, exc.strerror or exc)
    return summary


def _clean(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


TABLE_MAX_AGENTS = 32  # beyond this the table shows the worst agents; summary.json has them all
FAILURES_SHOWN = 8


def format_table(summary: dict[str, Any]) -> str:
    def f(v: Any, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    agents = summary["agents"]
    shown = agents
    if len(agents) > TABLE_MAX_AGENTS:  # the worst by steady error (never settled first), in id order
        worst = sorted(agents, key=lambda a: -(a.get("steady_max_m") or float("inf")))[:TABLE_MAX_AGENTS]
        shown = sorted(worst, key=lambda a: a["id"])
    lines = [f"{'agent':>5} {'settle0.1':>9} {'settle0.05':>10} {'rms_m':>7} {'max_m':>7} {'obs_m':>7} {'hz':>6} {'p99ms':>6} {'drop':>5}"]
    for a in shown:
        lines.append(
            f"{a['id']:>5} {f(a.get('settle_time_0p1_s'), '9.2f')} {f(a.get('settle_time_0p05_s'), '10.2f')} "
            f"{f(a.get('steady_rms_m'), '7.3f')} {f(a.get('steady_max_m'), '7.3f')} {f(a.get('observer_rms_m'), '7.3f')} "
            f"{f(a.get('loop_hz'), '6.1f')} {f(a.get('loop_period_p99_ms'), '6.2f')} {f(a.get('dropped_messages'), '5d')}")
    if shown is not agents:
        lines.append(f"({len(shown)} worst of {len(agents)} agents by steady error; every agent is in summary.json)")
    if summary.get("clock", {}).get("kind") == "real time" and "control_rate_hz" in summary:  # gcs up, not gcs sim
        note = behind_real_time({a["id"]: a.get("loop_hz") for a in agents}, summary["control_rate_hz"],
                                {a["id"]: a.get("skipped_ticks") or 0 for a in agents})
        if note:
            lines.append(note)
    failures = summary["failures"]
    if summary["passed"]:
        lines.append("PASSED")
    elif summary.get("stopped"):
        lines.append(f"FAILED: {summary['stopped']}")
    elif not failures:
        lines.append("FAILED: no synchronised start")
    else:
        items = list(failures.items())
        text = "; ".join(f"agent {aid}: {', '.join(why)}" for aid, why in items[:FAILURES_SHOWN])
        more = f" (and {len(items) - FAILURES_SHOWN} more agents, see summary.json)" if len(items) > FAILURES_SHOWN else ""
        lines.append(f"FAILED: {len(items)} of {len(agents)} agents: {text}{more}")
    return "\n".join(lines)
