"""A run directory's records as a whole: written for every agent at once (gcs sim: a CSV per agent, or one
NumPy .npz for a large swarm) and read whichever form they take (a CSV, the .npz, or the row log of an agent
that is still flying or was killed before it wrote its CSV, see rowlog.py).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .records import (SCHEMA, AgentTable, agent_csv_path, agent_json_path, read_facts, read_table, write_facts,
                      write_table)
from .rowlog import agent_rows_path, read_rows

COLUMNAR_FILE = "agents.npz"
COLUMNAR_MIN_AGENTS = 65  # from this many agents a run keeps one NumPy .npz instead of a CSV per agent
FACTS_FILE = "agents.json"
CATEGORIES = "__names"  # agents.npz: a text field is stored as codes, its names beside it
TIME_FIELDS = ("t_wall", "t_state")  # kept in float64: epoch seconds need 16 digits for milliseconds


def write_run_records(run_dir: Path, tables: dict[int, AgentTable], facts: dict[int, dict[str, Any]]) -> None:
    """Every agent's records (gcs sim): a CSV and a JSON per agent, or, for a large swarm, one agents.npz
    (every field as a (T, N, ...) array, the ids alongside) and one agents.json."""
    run_dir.mkdir(parents=True, exist_ok=True)
    if len(tables) < COLUMNAR_MIN_AGENTS:
        for aid, table in tables.items():
            write_table(agent_csv_path(run_dir, aid), table)
            write_facts(run_dir, aid, facts[aid])
        return
    ids = list(tables)
    columns: dict[str, np.ndarray] = {}
    for name, kind in SCHEMA:
        col = np.stack([np.asarray(getattr(tables[a], name)) for a in ids], axis=1)
        if kind == "s":  # categorical: small codes and their names (unicode arrays cost 4 bytes a character)
            names, codes = np.unique(col, return_inverse=True)
            columns[name], columns[name + CATEGORIES] = codes.reshape(col.shape).astype(np.uint8), names
        elif kind in ("xyz", "euler") or (kind == "f" and name not in TIME_FIELDS):
            columns[name] = col.astype(np.float32)  # cm-level figures need ~7 digits, not 16
        else:
            columns[name] = col
    np.savez(run_dir / COLUMNAR_FILE, ids=np.array(ids), **columns)  # uncompressed: writes at disk speed
    (run_dir / FACTS_FILE).write_text(json.dumps({str(a): facts[a] for a in ids}, default=str))


class RunRecords:
    """Reads a run directory's records, whichever form they take (per-agent CSV, agents.npz, or an agent's
    row log where its CSV is missing)."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = Path(run_dir)
        self._columns: dict[str, np.ndarray] | None = None
        self._index: dict[int, int] = {}
        self._facts: dict[str, Any] | None = None
        npz = self.run_dir / COLUMNAR_FILE
        if npz.exists():
            with np.load(npz, allow_pickle=False) as data:
                self._columns = {k: data[k] for k in data.files}
            self._index = {int(a): k for k, a in enumerate(self._columns["ids"])}
            self._facts = json.loads((self.run_dir / FACTS_FILE).read_text())

    def has(self, agent_id: int) -> bool:
        """Both records and facts of this agent are there."""
        if self._columns is not None:
            return agent_id in self._index
        return self.has_table(agent_id) and agent_json_path(self.run_dir, agent_id).exists()

    def has_table(self, agent_id: int) -> bool:
        if self._columns is not None:
            return agent_id in self._index
        return agent_csv_path(self.run_dir, agent_id).exists() or agent_rows_path(self.run_dir, agent_id).exists()

    def table(self, agent_id: int) -> AgentTable:
        """Raises OSError or ValueError for records that are missing or cannot be read."""
        if self._columns is None:
            csv_path = agent_csv_path(self.run_dir, agent_id)
            if not csv_path.exists() and agent_rows_path(self.run_dir, agent_id).exists():
                return read_rows(agent_rows_path(self.run_dir, agent_id))
            return read_table(csv_path)
        k, c = self._index[agent_id], self._columns
        return AgentTable(**{name: (c[name + CATEGORIES][c[name][:, k]] if kind == "s" else
                                    c[name][:, k].astype(float) if c[name].dtype == np.float32 else c[name][:, k])
                             for name, kind in SCHEMA})

    def facts(self, agent_id: int) -> dict[str, Any]:
        if self._facts is None:
            return read_facts(self.run_dir, agent_id)
        return self._facts[str(agent_id)]
