"""`gcs sweep`: a grid (cartesian product) of `gcs sim` runs over scenario overrides, one run directory
per grid point, and one table of the summary metrics per point (sweep.csv, sweep.json).

Every grid point is parsed and validated before the first one runs.
"""
from __future__ import annotations

import copy
import csv
import itertools
import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

import yaml

from gcs.errors import InputError
from gcs.scenario import Scenario, ScenarioError, load_scenario
from gcs.scenario.loader import apply_overrides

from .run import run_sim

log = logging.getLogger(__name__)

SWEEP_CSV = "sweep.csv"
SWEEP_JSON = "sweep.json"
SCENARIO_FILE = "scenario.yaml"
METRIC_COLUMNS = ("settle_time_0p1_s", "steady_max_m", "observer_rms_m")  # worst agent of each point
_OPENERS, _CLOSERS, _QUOTES = "[{(", "]})", "\"'"
_UNSAFE_DIR_CHARS = re.compile(r"[^A-Za-z0-9._=-]+")


class SweepError(InputError):
    """A malformed --set grid specification."""


@dataclass(frozen=True)
class SweepAxis:
    key: str  # full scenario key path, e.g. control.observer.k1
    values: tuple[str, ...]  # each parsed as YAML by the scenario loader


@dataclass(frozen=True)
class SweepPoint:
    index: int
    overrides: tuple[str, ...]  # "key=value", one per axis
    scenario: Scenario
    scenario_yaml: str  # the effective scenario, written into the point's run directory
    run_dir: Path


@dataclass(frozen=True)
class SweepPlan:
    config: str
    axes: tuple[SweepAxis, ...]
    points: tuple[SweepPoint, ...]
    duration_s: float | None  # None: each point's own scenario duration
    run_dir: Path


@dataclass(frozen=True)
class SweepRow:
    index: int
    values: tuple[str, ...]  # one per axis
    settle_time_0p1_s: float | None  # worst agent; None if any agent never settled
    steady_max_m: float | None
    observer_rms_m: float | None
    passed: bool
    run_dir: Path


def split_values(text: str) -> list[str]:
    """Split a comma list at top level, so `[1, 2, 3],[4, 5, 6]` gives two vectors."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in _QUOTES:
            quote = ch
        elif ch in _OPENERS:
            depth += 1
        elif ch in _CLOSERS:
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def parse_axes(specs: Iterable[str]) -> tuple[SweepAxis, ...]:
    axes: list[SweepAxis] = []
    for spec in specs:
        if "=" not in spec:
            raise SweepError(f"--set {spec!r}: expected key.path=v1,v2,...")
        key, text = (s.strip() for s in spec.split("=", 1))
        values = split_values(text)
        if not key or any(not v for v in values):
            raise SweepError(f"--set {spec!r}: expected a key path and non-empty values, e.g. control.observer.k1=10,20")
        if any(a.key == key for a in axes):
            raise SweepError(f"--set {key}: given twice; put all its values in one comma list")
        axes.append(SweepAxis(key, tuple(values)))
    if not axes:
        raise SweepError("nothing to sweep: give at least one --set key.path=v1,v2,...")
    return tuple(axes)


def point_dir_name(index: int, axes: tuple[SweepAxis, ...], values: tuple[str, ...]) -> str:
    label = "_".join(f"{a.key.split('.')[-1]}={v}" for a, v in zip(axes, values))
    return f"{index:03d}_{_UNSAFE_DIR_CHARS.sub('-', label)}"


def plan_sweep(config: str, specs: Iterable[str], duration_s: float | None, run_dir: Path,
               fixed: tuple[str, ...] = ()) -> SweepPlan:
    """`fixed`: overrides applied at every point (e.g. the link shorthands)."""
    """Every grid point parsed and validated; ScenarioError (naming the point) or SweepError otherwise."""
    axes = parse_axes(specs)
    if duration_s is not None and not duration_s > 0:
        raise SweepError(f"--duration must be > 0 s, got {duration_s}")
    raw: Any = None
    points = []
    for index, values in enumerate(itertools.product(*(a.values for a in axes))):
        overrides = fixed + tuple(f"{a.key}={v}" for a, v in zip(axes, values))
        try:
            scenario = load_scenario(config, overrides)
        except ScenarioError as exc:
            raise ScenarioError(f"grid point {index} ({', '.join(overrides)}): {exc}") from exc
        if raw is None:  # readable and valid YAML: load_scenario has just parsed it
            raw = yaml.safe_load(Path(config).read_text())
        effective = apply_overrides(copy.deepcopy(raw), overrides, config)
        points.append(SweepPoint(index, overrides, scenario, yaml.safe_dump(effective, sort_keys=False),
                                 run_dir / point_dir_name(index, axes, values)))
    return SweepPlan(config, axes, tuple(points), duration_s, run_dir)


def _worst(agents: list[dict[str, Any]], key: str) -> float | None:
    vals = [a.get(key) for a in agents]
    return None if not vals or any(v is None for v in vals) else float(max(vals))


def sweep_row(point: SweepPoint, summary: dict[str, Any]) -> SweepRow:
    agents = summary.get("agents", [])
    return SweepRow(
        index=point.index,
        values=tuple(o.split("=", 1)[1] for o in point.overrides),
        settle_time_0p1_s=_worst(agents, "settle_time_0p1_s"),
        steady_max_m=_worst(agents, "steady_max_m"),
        observer_rms_m=_worst(agents, "observer_rms_m"),
        passed=bool(summary.get("passed")),
        run_dir=point.run_dir,
    )


def run_sweep(plan: SweepPlan) -> list[SweepRow]:
    """Run every point in order; sweep.csv / sweep.json are rewritten after each, so a stopped sweep keeps its rows."""
    plan.run_dir.mkdir(parents=True, exist_ok=True)
    rows: list[SweepRow] = []
    for point in plan.points:
        point.run_dir.mkdir(parents=True, exist_ok=True)
        (point.run_dir / SCENARIO_FILE).write_text(point.scenario_yaml)
        duration = plan.duration_s if plan.duration_s is not None else point.scenario.duration_s
        log.info("point %d/%d: %s", point.index + 1, len(plan.points), ", ".join(point.overrides))
        summary = run_sim(point.scenario, duration, point.run_dir)
        rows.append(sweep_row(point, summary))
        write_results(plan, rows)
    return rows


def _row_dict(axes: tuple[SweepAxis, ...], row: SweepRow) -> dict[str, Any]:
    return {"index": row.index, **{a.key: yaml.safe_load(v) for a, v in zip(axes, row.values)},
            **{m: getattr(row, m) for m in METRIC_COLUMNS}, "passed": row.passed, "run_dir": str(row.run_dir)}


def write_results(plan: SweepPlan, rows: list[SweepRow]) -> None:
    dicts = [_row_dict(plan.axes, r) for r in rows]
    header = ["index", *(a.key for a in plan.axes), *METRIC_COLUMNS, "passed", "run_dir"]
    with (plan.run_dir / SWEEP_CSV).open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=header)
        writer.writeheader()
        writer.writerows({k: ("" if v is None else v) for k, v in d.items()} for d in dicts)
    (plan.run_dir / SWEEP_JSON).write_text(json.dumps({
        "config": plan.config,
        "duration_s": plan.duration_s,
        "links": plan.points[0].scenario.links.as_dict(plan.points[0].scenario.ids) if plan.points else {},
        "axes": {a.key: [yaml.safe_load(v) for v in a.values] for a in plan.axes},
        "points": dicts,
    }, indent=2, default=str))


def format_sweep_table(axes: tuple[SweepAxis, ...], rows: list[SweepRow]) -> str:
    """One line per grid point: the override values, then the worst agent's metrics; '-' means never / none."""
    def f(v: float | None, width: int, fmt: str) -> str:
        return f"{'-':>{width}}" if v is None else f"{v:{width}{fmt}}"

    widths = [max(len(a.key), *(len(v) for v in a.values)) for a in axes]
    head = " ".join(f"{a.key:>{w}}" for a, w in zip(axes, widths))
    lines = [f"{'#':>3} {head} {'settle0.1_s':>11} {'max_m':>7} {'obs_rms_m':>9} {'passed':>6}"]
    for r in rows:
        vals = " ".join(f"{v:>{w}}" for v, w in zip(r.values, widths))
        lines.append(f"{r.index:>3} {vals} {f(r.settle_time_0p1_s, 11, '.2f')} {f(r.steady_max_m, 7, '.3f')} "
                     f"{f(r.observer_rms_m, 9, '.3f')} {('yes' if r.passed else 'no'):>6}")
    lines.append(f"{sum(r.passed for r in rows)} of {len(rows)} grid points passed "
                 "(settle and max over agents, worst agent shown)")
    return "\n".join(lines)
