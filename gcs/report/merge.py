"""One run from its parts: a swarm flown by several `gcs up --only` (one per machine), or started by hand with
`gcs start`, leaves its records in more than one directory, or none of them with a summary. `merge_runs` copies
every part's agent records into one directory and `ensure_summary` judges it from the records, so `gcs report`
and `gcs web` read it as any run."""
from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

from gcs.errors import InputError

from gcs.scenario.run_records import RunRecords
from .run_data import META_FILE, SCENARIO_FILE, SUMMARY_FILE, ReportError, load_scenario_of_run
from .summary import format_table, summarise

log = logging.getLogger(__name__)

AGENT_FILES = ("agent_{id}.csv", "agent_{id}.json", "agent_{id}.tlog", "agent_{id}.ulg", "agent_{id}.mcap")


def run_start(run_dir: Path) -> float | None:
    """The run's synchronised start (wall time): meta.json's (written by the coordinator), else the agents' own
    (each records the t0 it flew on), else None."""
    meta = run_dir / META_FILE
    if meta.exists():
        try:
            t0 = json.loads(meta.read_text()).get("t0_wall")
        except ValueError as exc:
            raise ReportError(f"{meta}: cannot read: {exc}") from exc
        if isinstance(t0, (int, float)):
            return float(t0)
    scenario = load_scenario_of_run(run_dir)
    records = RunRecords(run_dir)
    starts = {records.facts(i).get("t0_wall") for i in scenario.ids if records.has(i)}
    starts = sorted(float(t) for t in starts if isinstance(t, (int, float)))
    if len(starts) > 1 and starts[-1] - starts[0] > 0.01:
        log.warning("%s: the agents flew on different starts (%s): using the first", run_dir,
                    ", ".join(f"{t:.3f}" for t in starts))
    return starts[0] if starts else None


def ensure_summary(run_dir: Path) -> bool:
    """Write summary.json from the records where a run has none (a coordinator that wrote elsewhere, agents
    started by hand). True when it wrote one."""
    if (run_dir / SUMMARY_FILE).exists():
        return False
    if not (run_dir / SCENARIO_FILE).exists():
        raise ReportError(f"{run_dir}: not a run directory (no {SUMMARY_FILE}, no {SCENARIO_FILE}): write one with "
                          "gcs sim or gcs up, or give the agents' --run-dir")
    scenario = load_scenario_of_run(run_dir)
    records = RunRecords(run_dir)
    ids = tuple(i for i in scenario.ids if records.has(i))
    if not ids:
        raise ReportError(f"{run_dir}: no agent records (agent_<id>.csv and .json): is it the agents' --run-dir?")
    summary = summarise(scenario, run_dir, run_start(run_dir), agent_ids=ids,
                        extra={"summarised_from": "the agents' records"})
    log.info("%s: no summary.json: judged from the records of agents %s\n%s", run_dir, ", ".join(map(str, ids)),
             format_table(summary))
    return True


def merge_runs(parts: list[Path], out: Path) -> Path:
    """Copy the records of every part into `out` (created), with the scenario of the parts (which must agree)
    and the coordinator's meta.json; a second copy of one agent's records is an error, not a choice."""
    for p in parts:
        if not p.is_dir():
            raise InputError(f"{p}: not a directory")
        if (p / "agents.json").exists():
            raise InputError(f"{p}: a gcs sim run of a large swarm (agents.npz, agents.json) has no parts to merge")
    scenarios = [p / SCENARIO_FILE for p in parts if (p / SCENARIO_FILE).exists()]
    if not scenarios:
        raise InputError(f"none of {', '.join(map(str, parts))} has a {SCENARIO_FILE}: were they written by gcs up?")
    texts = {s.read_bytes() for s in scenarios}
    if len(texts) > 1:
        raise InputError("the parts flew different scenarios: " + ", ".join(map(str, scenarios))
                         + " differ (merge the parts of one run)")
    out.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(scenarios[0], out / SCENARIO_FILE)
    metas = [p / META_FILE for p in parts if (p / META_FILE).exists()]
    with_start = [m for m in metas if json.loads(m.read_text() or "{}").get("t0_wall") is not None]
    if with_start or metas:
        shutil.copyfile((with_start or metas)[0], out / META_FILE)
    scenario = load_scenario_of_run(out)
    owner: dict[int, Path] = {}
    for p in parts:
        for i in scenario.ids:
            files = [p / f.format(id=i) for f in AGENT_FILES if (p / f.format(id=i)).exists()]
            if not files:
                continue
            if i in owner:
                raise InputError(f"agent {i} has records in both {owner[i]} and {p}: which part flew it?")
            owner[i] = p
            for f in files:
                shutil.copyfile(f, out / f.name)
        if (p / "logs").is_dir():
            shutil.copytree(p / "logs", out / "logs", dirs_exist_ok=True)
    missing = [i for i in scenario.ids if i not in owner]
    if missing:
        log.warning("no records of agent(s) %s in any part", ", ".join(map(str, missing)))
    (out / SUMMARY_FILE).unlink(missing_ok=True)
    ensure_summary(out)
    return out
