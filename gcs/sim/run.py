"""Write a `gcs sim` result as the same run directory `gcs up` writes (CSV per agent, summary.json)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcs.agent.recorder import COLUMNS, agent_csv_path, agent_json_path
from gcs.report.summary import summarise
from gcs.scenario.model import Scenario

from .engine import LinkModel, SimResult, simulate

SIM_EPOCH = 0.0  # sim time is written as t_wall; the synchronised start and OFFBOARD are both at 0


def write_run_dir(scenario: Scenario, result: SimResult, run_dir: Path) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    period_ms = float(np.diff(result.t).mean() * 1000.0) if len(result.t) > 1 else float("nan")
    n_t = len(result.t)
    fresh_nbrs = (scenario.topology.w > 0).sum(axis=1)
    for i, a in enumerate(scenario.agents):
        numeric = np.column_stack(
            [result.t + SIM_EPOCH]
            + [result.p[:, i], result.v[:, i], result.p_hat[:, i], result.v_hat[:, i], result.eta[:, i], result.eta_d[:, i]]
            + [result.thrust[:, i], np.zeros(n_t), np.full(n_t, period_ms), np.full(n_t, fresh_nbrs[i]),
               np.full(n_t, int(scenario.topology.b[i] > 0))])
        row_format = "%.6f,flying,OFFBOARD,1,1," + ",".join(["%.6f"] * (numeric.shape[1] - 1))
        with agent_csv_path(run_dir, a.id).open("w") as fh:
            fh.write(",".join(COLUMNS) + "\n")
            fh.writelines(row_format % tuple(row) + "\n" for row in numeric.tolist())
        agent_json_path(run_dir, a.id).write_text(json.dumps({
            "id": a.id, "engaged_wall": SIM_EPOCH, "t0_wall": SIM_EPOCH, "final_phase": "done", "failure": None,
            "dropped_messages": 0, "stale_neighbour_events": 0, "loop_hz": 1000.0 / period_ms,
            "loop_period_p50_ms": period_ms, "loop_period_p99_ms": period_ms, "state_age_p99_ms": 0.0}))


def run_sim(scenario: Scenario, duration_s: float, run_dir: Path, link: LinkModel, config: str | None = None,
            overrides: tuple[str, ...] = ()) -> dict:
    result = simulate(scenario, duration_s, link)
    write_run_dir(scenario, result, run_dir)
    if config is not None:  # the file as given plus the overrides, as `gcs up` records them
        (run_dir / "scenario.yaml").write_text(Path(config).read_text())
        (run_dir / "meta.json").write_text(json.dumps({"t0_wall": SIM_EPOCH, "config": config, "overrides": list(overrides)}))
    return summarise(scenario, run_dir, SIM_EPOCH, extra={"engine": "sim", "duration_s": duration_s,
                                                         "link": {"delay_s": link.delay_s, "loss": link.loss, "seed": link.seed},
                                                         "run_dir": str(run_dir)})
