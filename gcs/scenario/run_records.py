"""A run directory's agent records as one reads them (`RunRecords`: the per-agent CSVs and JSONs, or agents.npz),
and agents.npz: every agent's records in one columnar file, the one format a user's script reads at any size.

A long table: one row per agent and tick, the CSV's own columns (`p_x`, `p_y`, ..., see `records.COLUMNS`) plus
`agent`, each column a flat NumPy array, so `pandas.DataFrame(dict(numpy.load("agents.npz")))` is the whole run.
Text columns (`phase`, `mode`) are small codes with their names beside them (`phase__names`); times are float64
(epoch seconds need 16 digits for milliseconds), the other floats float32 (cm-level figures need 7). Written by
`gcs sim` for every run and by `gcs up` at the end of its flight, beside the agents' CSVs (which the agents write
as they fly); runs written before this layout, (T, N) arrays with `ids`, are still read."""
from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .records import (AXES, SCHEMA, AgentTable, _column_names, agent_csv_path, agent_json_path, read_facts,
                      read_table, write_facts, write_table)

COLUMNAR_FILE = "agents.npz"
COLUMNAR_MIN_AGENTS = 65  # from this many agents gcs sim writes agents.npz alone, no CSV per agent
FACTS_FILE = "agents.json"  # the facts of a run without a JSON per agent
AGENT_COLUMN = "agent"
CATEGORIES = "__names"  # a text column's names; the column holds their codes
TIME_COLUMNS = ("t_wall", "t_state")


def write_columnar(run_dir: Path, tables: dict[int, AgentTable]) -> Path:
    """Every agent's table into `run_dir/agents.npz` (written beside it and moved there: a reader finds the whole
    file or none)."""
    ids = list(tables)
    columns: dict[str, np.ndarray] = {AGENT_COLUMN: np.concatenate(
        [np.full(len(tables[a]), a, dtype=np.int32) for a in ids]) if ids else np.zeros(0, np.int32)}
    for name, kind in SCHEMA:
        parts = [np.asarray(getattr(tables[a], name)) for a in ids]
        col = np.concatenate(parts) if parts else np.zeros((0, 3) if kind in AXES else 0)
        if kind == "s":
            names, codes = np.unique(col.astype(str), return_inverse=True)
            columns[name], columns[name + CATEGORIES] = codes.reshape(-1).astype(np.uint8), names
        elif kind in AXES:
            for j, column in enumerate(_column_names(name, kind)):
                columns[column] = col[:, j].astype(np.float32)
        elif kind == "f":
            columns[name] = col.astype(np.float64 if name in TIME_COLUMNS else np.float32)
        else:
            columns[name] = col.astype(np.int64 if kind == "i" else bool)
    path = run_dir / COLUMNAR_FILE
    part = run_dir / (COLUMNAR_FILE + ".part.npz")
    try:
        np.savez(part, **columns)  # uncompressed: writes at disk speed
        part.replace(path)
    finally:
        part.unlink(missing_ok=True)
    return path


class ColumnarRecords:
    """agents.npz read back, agent by agent, in either layout."""

    def __init__(self, path: Path) -> None:
        try:
            with np.load(path, allow_pickle=False) as data:
                self._c = {k: data[k] for k in data.files}
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{path}: cannot be read ({exc})") from exc
        self.long = AGENT_COLUMN in self._c
        try:
            if self.long:
                agents = self._c[AGENT_COLUMN]
                # each agent's rows, in file order: one stable sort (a mask per agent would be O(N x rows))
                order = np.argsort(agents, kind="stable")
                keys, starts = np.unique(agents[order], return_index=True)
                bounds = np.append(starts, len(order))
                rows = {int(a): order[bounds[k]:bounds[k + 1]] for k, a in enumerate(keys.tolist())}
                first = {int(a): int(r[0]) for a, r in rows.items()}
                self.ids = tuple(sorted(rows, key=first.__getitem__))  # in order of first appearance
                self._rows = rows
            else:
                self.ids = tuple(int(a) for a in self._c["ids"])
        except KeyError as exc:
            raise ValueError(f"{path}: cannot be read (no {exc})") from exc
        self._column: dict[int, int] = {}  # each agent's column: a dict, not `ids.index` (O(N) per agent at 10,000)
        for k, a in enumerate(self.ids):
            self._column.setdefault(a, k)  # the first, as `ids.index` found it

    def holds(self, agent_id: int) -> bool:
        return agent_id in self._column

    def table(self, agent_id: int) -> AgentTable:
        c = self._c
        if not self.long:  # (T, N) arrays, one column per agent
            k = self._column[agent_id]
            return AgentTable(**{name: (c[name + CATEGORIES][c[name][:, k]] if kind == "s" else
                                        c[name][:, k].astype(float) if c[name].dtype == np.float32 else c[name][:, k])
                                 for name, kind in SCHEMA})
        rows = self._rows[agent_id]
        out = {}
        for name, kind in SCHEMA:
            if kind == "s":
                out[name] = c[name + CATEGORIES][c[name][rows]]
            elif kind in AXES:
                out[name] = np.column_stack([c[col][rows].astype(float) for col in _column_names(name, kind)])
            elif kind == "f":
                out[name] = c[name][rows].astype(float)
            else:
                out[name] = c[name][rows]
        return AgentTable(**out)


def write_run_records(run_dir: Path, tables: dict[int, AgentTable], facts: dict[int, dict[str, Any]],
                      per_agent: bool | None = None) -> None:
    """Every agent's records (gcs sim): agents.npz always; below COLUMNAR_MIN_AGENTS (or with `per_agent`) also a
    CSV and a JSON per agent, else the facts in one agents.json."""
    run_dir.mkdir(parents=True, exist_ok=True)
    write_columnar(run_dir, tables)
    if len(tables) < COLUMNAR_MIN_AGENTS if per_agent is None else per_agent:
        for aid, table in tables.items():
            write_table(agent_csv_path(run_dir, aid), table)
            write_facts(run_dir, aid, facts[aid])
    else:
        (run_dir / FACTS_FILE).write_text(json.dumps({str(a): facts[a] for a in tables}, default=str))


def write_companion(run_dir: Path, ids: tuple[int, ...]) -> Path | None:
    """agents.npz beside the CSVs the agents wrote as they flew (gcs up, at the end): the agents of `ids` that
    left records. None when none did."""
    records = RunRecords(run_dir)
    tables = {}
    for aid in ids:
        if records.has_table(aid):
            try:
                tables[aid] = records.table(aid)
            except ValueError:
                continue
    return write_columnar(run_dir, tables) if tables else None


class RunRecords:
    """Reads a run directory's records, whichever form they take: an agent's own CSV and JSON where it wrote
    them (full precision), else agents.npz and agents.json."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        npz = self.run_dir / COLUMNAR_FILE
        self._columnar = ColumnarRecords(npz) if npz.exists() else None
        self._facts: dict[str, Any] | None = None

    def has(self, agent_id: int) -> bool:
        """The records of this agent are there (its facts may not be: an agent killed in flight writes none)."""
        return self.has_table(agent_id)

    def has_facts(self, agent_id: int) -> bool:
        return agent_json_path(self.run_dir, agent_id).exists() or (self.run_dir / FACTS_FILE).exists()

    def has_table(self, agent_id: int) -> bool:
        return agent_csv_path(self.run_dir, agent_id).exists() or (
            self._columnar is not None and self._columnar.holds(agent_id))

    def table(self, agent_id: int) -> AgentTable:
        csv_path = agent_csv_path(self.run_dir, agent_id)
        if csv_path.exists() or self._columnar is None:
            return read_table(csv_path)
        return self._columnar.table(agent_id)

    def facts(self, agent_id: int) -> dict[str, Any]:
        if agent_json_path(self.run_dir, agent_id).exists():
            return read_facts(self.run_dir, agent_id)
        if not (self.run_dir / FACTS_FILE).exists():
            return {}
        if self._facts is None:  # read when first asked (a replay needs only the tables)
            self._facts = json.loads((self.run_dir / FACTS_FILE).read_text())
        return self._facts.get(str(agent_id), {})
