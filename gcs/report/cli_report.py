"""`gcs report RUN_DIR`: the figures of `figures` as PNGs plus a `report.md` in RUN_DIR/report/."""
from __future__ import annotations

import logging
from pathlib import Path

from .figures import FIGURES, FigureSpec, FigureStyle, require_matplotlib
from .run_data import ReportError, RunData, load_run, load_scenario_of_run
from .summary import format_table
from .true_poses import TrueError, true_error_lines, true_errors

log = logging.getLogger(__name__)

REPORT_DIR = "report"
REPORT_MD = "report.md"

__all__ = ["REPORT_DIR", "REPORT_MD", "ReportError", "render_markdown", "run_report"]


def render_markdown(run: RunData, figures: tuple[FigureSpec, ...], true: list[TrueError] | None = None) -> str:
    """report.md: verdict, the summary table of summary.json, the vehicles' true errors from their flight logs
    (`true`: None when they could not be read), and links to the figures (same folder)."""
    s = run.summary
    cr = s.get("criteria", {})
    verdict = "PASSED" if s.get("passed") else "FAILED"
    lines = [
        f"# {run.name}: run report",
        "",
        f"Run directory `{run.run_dir}`; engine `{s.get('engine', 'processes')}`; "
        f"duration {s.get('duration_s', '-')} s; **{verdict}**.",
        "",
        f"Criteria: formation error below {cr.get('settle_threshold_m')} m from {cr.get('settle_by_s')} s on, "
        f"steady max below {cr.get('steady_max_m')} m (last half of the flight).",
        "",
        "## Summary (summary.json)",
        "",
        "```text",
        format_table(s),
        "```",
        "",
    ]
    if not run.has_start:
        lines += ["The run never reached its synchronised start: times count from its first row.", ""]
    if run.missing_ids:
        lines += [f"No data for agent(s) {', '.join(map(str, run.missing_ids))}.", ""]
    if true:
        lines += ["## The vehicles' own logs (vehicle_<id>.ulg)", "",
                  "The formation error of each vehicle's true position, as its flight log recorded it, over the same "
                  "steady window; the last column is the agent's figure from its own records (the state it was sent).",
                  "", *true_error_lines(true), ""]
    lines += ["## Figures", ""]
    for spec in figures:
        lines += [f"### [{spec.caption}]({spec.filename})", "", f"![{spec.caption}]({spec.filename})", ""]
    return "\n".join(lines)


def run_report(run_dir: Path, style: FigureStyle = FigureStyle(),
               figures: tuple[FigureSpec, ...] = FIGURES) -> list[Path]:
    """Write the figures and report.md into run_dir/report/; returns the files written, report.md last.

    Raises ReportError (PlotDependencyError without matplotlib) before writing anything."""
    if figures:
        require_matplotlib()
    run = load_run(Path(run_dir))
    out_dir = Path(run_dir) / REPORT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for spec in figures:
        path = out_dir / spec.filename
        spec.build(run, style).savefig(path)
        log.info("wrote %s", path)
        written.append(path)
    try:
        true = true_errors(run, load_scenario_of_run(Path(run_dir)))
    except ReportError as exc:  # a run without its scenario copy: the report, without the flight logs' section
        log.warning("%s: the flight logs are not read: %s", run_dir, exc)
        true = None
    md = out_dir / REPORT_MD
    md.write_text(render_markdown(run, figures, true))
    written.append(md)
    return written
