"""`gcs sim` and `gcs sweep` on the command line: their flags and handlers (the engine is `engine`, the grid
`sweep`)."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gcs.report.mcap_export import export_run_mcap
from gcs.report.run_dirs import default_run_dir, mark_latest
from gcs.report.summary import format_table
from gcs.runtime import StopFlag
from gcs.scenario import load_scenario
from gcs.scenario.flags import json_flag, link_flags, link_overrides, scenario_flag, seconds, set_flag
from gcs.scenario.preflight import preflight

from .run import fly_and_write
from .sweep import format_sweep_table, plan_sweep, run_sweep


def sim_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    p.add_argument("--duration", type=seconds, default=None, help="simulated flight time (s)")
    p.add_argument("--run-dir", type=Path, default=None, help="where to write data and summary.json")
    link_flags(p)
    set_flag(p)
    json_flag(p)


def sim(args: argparse.Namespace, stop: StopFlag) -> int:
    overrides = (*args.overrides, *link_overrides(args))
    scenario = preflight(args.config, overrides, flies=False)
    run_dir = args.run_dir or default_run_dir(scenario)
    flown = fly_and_write(scenario, args.duration or scenario.duration_s, run_dir, args.config, overrides)
    summary = flown.summary
    export_run_mcap(run_dir, logged_poses=flown.logged_poses)
    table = sys.stderr if args.json else sys.stdout
    print(format_table(summary), file=table)
    print(f"run directory: {run_dir}", file=table)
    mark_latest(run_dir)
    if args.json:
        print(json.dumps({**summary, "run_dir": str(run_dir)}))
    return 0 if summary["passed"] else 1


def sweep_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    p.add_argument("--set", dest="grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="one grid axis, e.g. --set control.observer.k1=10,20,30 (repeatable: cartesian product)")
    p.add_argument("--duration", type=seconds, default=None, help="simulated flight time of each point (s)")
    p.add_argument("--run-dir", type=Path, default=None, help="sweep directory: one subdirectory per point, sweep.csv/json")
    link_flags(p)
    json_flag(p)


def sweep(args: argparse.Namespace, stop: StopFlag) -> int:
    default_dir = default_run_dir(load_scenario(args.config))
    plan = plan_sweep(args.config, args.grid, args.duration, args.run_dir or default_dir.with_name(f"{default_dir.name}-sweep"),
                      fixed=link_overrides(args))
    rows = run_sweep(plan)
    table = sys.stderr if args.json else sys.stdout
    print(format_sweep_table(plan.axes, rows), file=table)
    print(f"sweep directory: {plan.run_dir}", file=table)
    if args.json:
        sweep_json = plan.run_dir / "sweep.json"
        points = json.loads(sweep_json.read_text()) if sweep_json.exists() else []
        print(json.dumps({"sweep_dir": str(plan.run_dir), "points": points}))
    return 0 if any(r.passed for r in rows) else 1
