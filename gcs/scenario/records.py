"""The run directory's per-agent records, defined once beneath the agent and the reports: one row per
control tick, written by the agent
(`AgentRow`, row by row) and by `gcs sim` (`AgentTable`, whole columns), read by the summary and the
figures through the same schema. CSV on disk; every column named by the schema below.
"""
from __future__ import annotations

import csv
import json
import logging
import re
import time
from dataclasses import dataclass, fields
from operator import attrgetter
from pathlib import Path
from typing import IO, Any

import numpy as np

from gcs.control.formation import formation_error

log = logging.getLogger(__name__)

AXES = {"xyz": ("x", "y", "z"), "euler": ("phi", "theta", "psi")}
# (field, kind): kind "f" float, "s" text, "b" 0/1, "i" integer, "xyz" / "euler" a 3-vector in three columns
SCHEMA: tuple[tuple[str, str], ...] = (
    ("t_wall", "f"),  # wall time the setpoint was sent (s)
    ("t_state", "f"),  # wall time of the vehicle state the tick used (s)
    ("phase", "s"),
    ("mode", "s"),
    ("armed", "b"),
    ("engaged", "b"),
    ("p", "xyz"),  # world ENU (m)
    ("v", "xyz"),
    ("p_hat", "xyz"),
    ("v_hat", "xyz"),
    ("eta", "euler"),  # attitude, ZYX (rad)
    ("eta_d", "euler"),  # attitude reference (eq. 19)
    ("thrust", "f"),  # normalised, NaN when no setpoint was sent
    ("state_age_ms", "f"),
    ("period_ms", "f"),
    ("n_neighbours_fresh", "i"),
    ("leader_fresh", "b"),
)


def _column_names(name: str, kind: str) -> list[str]:
    return [f"{name}_{c}" for c in AXES[kind]] if kind in AXES else [name]


COLUMNS: tuple[str, ...] = tuple(c for name, kind in SCHEMA for c in _column_names(name, kind))


@dataclass(frozen=True, kw_only=True)
class AgentRow:
    t_wall: float
    t_state: float
    phase: str
    mode: str
    armed: bool
    engaged: bool
    p: np.ndarray
    v: np.ndarray
    p_hat: np.ndarray
    v_hat: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    thrust: float
    state_age_ms: float
    period_ms: float
    n_neighbours_fresh: int
    leader_fresh: bool


@dataclass(frozen=True)
class AgentTable:
    """The same fields as AgentRow, as columns: (T,) or (T, 3) arrays."""

    t_wall: np.ndarray
    t_state: np.ndarray
    phase: np.ndarray
    mode: np.ndarray
    armed: np.ndarray
    engaged: np.ndarray
    p: np.ndarray
    v: np.ndarray
    p_hat: np.ndarray
    v_hat: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    thrust: np.ndarray
    state_age_ms: np.ndarray
    period_ms: np.ndarray
    n_neighbours_fresh: np.ndarray
    leader_fresh: np.ndarray

    def __len__(self) -> int:
        return len(self.t_wall)

    def formation_error(self, offset: np.ndarray, p0: np.ndarray) -> np.ndarray:
        """(T,) ||p_i - f_i - p0(t)|| (Def. 1)."""
        return formation_error(self.p, offset, p0)

    def observer_error(self, offset: np.ndarray, p0: np.ndarray) -> np.ndarray:
        """(T,) ||phat_i - f_i - p0(t)||."""
        return formation_error(self.p_hat, offset, p0)


assert [f.name for f in fields(AgentRow)] == [name for name, _ in SCHEMA] == [f.name for f in fields(AgentTable)]


def agent_csv_path(run_dir: Path, agent_id: int) -> Path:
    return run_dir / f"agent_{agent_id}.csv"


def agent_json_path(run_dir: Path, agent_id: int) -> Path:
    return run_dir / f"agent_{agent_id}.json"


_FIELD_FORMAT = {"f": "%.6f", "b": "%d", "i": "%d", "s": "%s"}
_ROW_FORMAT = ",".join(",".join(["%.6f"] * 3) if kind in AXES else _FIELD_FORMAT[kind] for _, kind in SCHEMA) + "\n"
_ROW_FIELDS = attrgetter(*(name for name, _ in SCHEMA))
_IS_AXES = tuple(kind in AXES for _, kind in SCHEMA)
_NOT_FINITE = re.compile(r"-?inf")


def _nan_for_inf(text: str) -> str:
    """Every non-finite number as "nan" (%f writes inf and -inf; no phase or mode holds "inf")."""
    return _NOT_FINITE.sub("nan", text) if "inf" in text else text


def format_row(row: AgentRow) -> str:
    """One CSV line (as write_table writes them): floats to 6 decimals, every non-finite as "nan" (one format
    string for the row: the agent writes one per tick)."""
    flat: list[Any] = []
    for value, axes in zip(_ROW_FIELDS(row), _IS_AXES):
        if axes:
            flat.extend(value.tolist() if isinstance(value, np.ndarray) else value)  # floats format faster
        else:
            flat.append(value)
    return _nan_for_inf(_ROW_FORMAT % tuple(flat))


class RowWriter:
    """Rows to one agent's CSV, buffered and flushed at least every `FLUSH_S` (a killed agent loses at most that
    much), appended to what an earlier life of the agent wrote (a restart). A write that fails (a full disk, a
    permission) stops the records, never the flight: it is counted and said (`problem`), and the rows after it are
    counted as lost."""

    BUFFER_BYTES = 1 << 16
    FLUSH_S = 0.1

    def __init__(self, path: Path, clock=time.monotonic) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ",".join(COLUMNS) + "\n"
        again = path.exists() and path.stat().st_size > 0 and _first_line(path) == header
        cut = again and not _ends_with_newline(path)
        self._file: IO[str] | None = path.open("a" if again else "w", newline="", buffering=self.BUFFER_BYTES)
        self._file.write(("\n" if cut else "") if again else header)  # a row cut by a kill ends where it stopped
        self._clock, self._flushed = clock, clock()
        self.path, self.rows, self.lost = path, 0, 0
        self.problem: str | None = None

    def write(self, row: AgentRow) -> None:
        if self._file is None:
            self.lost += 1
            return
        try:
            self._file.write(format_row(row))
            self.rows += 1
            now = self._clock()
            if now - self._flushed >= self.FLUSH_S:
                self._flushed = now
                self._file.flush()
        except OSError as exc:
            self._failed(exc)

    def _failed(self, exc: OSError) -> None:
        self.problem = f"{self.path}: records stopped after {self.rows} rows: {exc.strerror or exc}"
        log.error("%s; the flight goes on without them", self.problem)
        file, self._file = self._file, None
        try:
            file.close()
        except OSError:
            pass

    def close(self) -> None:
        if self._file is not None:
            try:
                self._file.close()
            except OSError as exc:
                self._failed(exc)
            self._file = None


def _first_line(path: Path) -> str:
    with path.open() as fh:
        return fh.readline()


def _ends_with_newline(path: Path) -> bool:
    with path.open("rb") as fh:
        fh.seek(-1, 2)
        return fh.read(1) == b"\n"


CHUNK_ROWS = 10_000  # rows converted and formatted at a time: a long table's text never sits whole in memory


def write_table(path: Path, table: AgentTable) -> None:
    """A whole table at once (gcs sim), with the agent's format string for every row (format_row), in chunks.
    Written beside `path` and moved there when complete, so a reader finds the whole file or none."""
    path.parent.mkdir(parents=True, exist_ok=True)
    columns = [(np.asarray(getattr(table, name)), kind) for name, kind in SCHEMA]
    part = path.with_name(path.name + ".part")
    try:
        with part.open("w", newline="") as fh:
            fh.write(",".join(COLUMNS) + "\n")
            for k in range(0, len(table), CHUNK_ROWS):
                cols: list[list[Any]] = []
                for arr, kind in columns:
                    chunk = arr[k:k + CHUNK_ROWS]
                    if kind in AXES:
                        cols += [chunk[:, j].astype(float).tolist() for j in range(3)]
                    elif kind == "f":
                        cols.append(chunk.astype(float).tolist())
                    elif kind in ("b", "i"):
                        cols.append(chunk.astype(int).tolist())
                    else:
                        cols.append(chunk.astype(str).tolist())
                fh.write(_nan_for_inf("".join([_ROW_FORMAT % r for r in zip(*cols)])))
        part.replace(path)
    finally:
        part.unlink(missing_ok=True)


def read_table(path: Path) -> AgentTable:
    """An agent's CSV, up to its last whole row: a file cut short (its writer was killed, the disk filled) loses its
    partial last row, with a warning."""
    text = path.read_text(errors="replace")
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise ValueError(f"{path}: empty (no header)")
    if not text.endswith("\n") and len(rows) > 1:
        log.warning("%s: its last row is cut short (the writer stopped mid-row): read up to the row before", path)
        rows = rows[:-1]
    header, body = rows[0], rows[1:]
    whole = [r for r in body if len(r) == len(header)]
    if len(whole) < len(body):
        log.warning("%s: %d row(s) without every column skipped", path, len(body) - len(whole))
        body = whole
    at = {name: k for k, name in enumerate(header)}
    missing = [c for c in COLUMNS if c not in at]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing[:5]}")
    out: dict[str, np.ndarray] = {}
    for name, kind in SCHEMA:
        cols = _column_names(name, kind)
        data = [[r[at[c]] for c in cols] for r in body]
        if kind == "s":
            out[name] = np.array([d[0] for d in data], dtype=str)
            continue
        arr = np.array(data, dtype=float).reshape(len(body), len(cols))
        if kind in AXES:
            out[name] = arr
        elif kind == "b":
            out[name] = arr[:, 0] > 0.5
        elif kind == "i":
            out[name] = arr[:, 0].astype(int)
        else:
            out[name] = arr[:, 0]
    return AgentTable(**out)


def write_facts(run_dir: Path, agent_id: int, facts: dict[str, Any]) -> None:
    """Written beside the file and moved into place: a reader finds the whole facts or none (a full disk)."""
    path = agent_json_path(run_dir, agent_id)
    part = path.with_name(path.name + ".part")
    try:
        part.write_text(json.dumps(facts, indent=2, default=str))
        part.replace(path)
    finally:
        part.unlink(missing_ok=True)


def read_facts(run_dir: Path, agent_id: int) -> dict[str, Any]:
    """The agent's facts; {} (with a warning) for a file cut short or not JSON: its rows still count."""
    path = agent_json_path(run_dir, agent_id)
    try:
        facts = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        log.warning("%s: unreadable (%s): the agent's rows are judged without its facts", path, exc)
        return {}
    return facts if isinstance(facts, dict) else {}
