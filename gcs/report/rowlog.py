"""An agent's records in flight: each tick's row packed into one fixed binary record, and the CSV written
from them when the agent stops (as PX4 logs: binary in flight, text afterwards). Formatting a row as text
costs ~4 us of `%` formatting alone; packing it costs ~1 us.

The file, agent_<i>.rows, is a NumPy .npy version 1.0 header (the record's dtype, derived from
`records.SCHEMA`; stated shape 0) followed by the records, appended as they come. The number of records is
what the file holds, so it can be read while the agent still writes it, or after the agent was killed (a
partly written last record is left out): `RunRecords` reads it wherever the CSV is missing.
"""
from __future__ import annotations

import logging
import struct
from operator import attrgetter
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.lib import format as npy

from .records import AXES, SCHEMA, AgentRow, AgentTable, agent_csv_path, write_table

log = logging.getLogger(__name__)

TEXT_BYTES = 16  # phase and mode: the longest is 10 characters (tests/report/test_rowlog.py)
_DTYPES = {"f": ("<f8", "d"), "b": ("?", "?"), "i": ("<i4", "i"), "s": (f"S{TEXT_BYTES}", f"{TEXT_BYTES}s")}
ROW_DTYPE = np.dtype([(name, "<f8", (3,)) if kind in AXES else (name, _DTYPES[kind][0]) for name, kind in SCHEMA])
_PACK = struct.Struct("<" + "".join("ddd" if kind in AXES else _DTYPES[kind][1] for _, kind in SCHEMA)).pack
assert struct.calcsize("<" + "".join("ddd" if k in AXES else _DTYPES[k][1] for _, k in SCHEMA)) == ROW_DTYPE.itemsize
_FIELDS = attrgetter(*(name for name, _ in SCHEMA))
_KINDS = tuple("axes" if kind in AXES else kind for _, kind in SCHEMA)
_HEADER = {"descr": npy.dtype_to_descr(ROW_DTYPE), "fortran_order": False, "shape": (0,)}


def agent_rows_path(run_dir: Path, agent_id: int) -> Path:
    return agent_csv_path(run_dir, agent_id).with_suffix(".rows")


class _Texts(dict):
    """Each text field's bytes, encoded once (a few phases and modes); longer ones cut, with a warning."""

    def __missing__(self, text: str) -> bytes:
        raw = text.encode()
        if len(raw) > TEXT_BYTES:
            log.warning("record text %r is longer than %d bytes: cut", text, TEXT_BYTES)
        self[text] = raw[:TEXT_BYTES]
        return self[text]


_TEXTS = _Texts()


def pack_row(row: AgentRow) -> bytes:
    """One record of ROW_DTYPE."""
    flat: list[Any] = []
    for value, kind in zip(_FIELDS(row), _KINDS):
        if kind == "axes":
            flat.extend(value.tolist() if isinstance(value, np.ndarray) else value)
        elif kind == "s":
            flat.append(_TEXTS[value])
        else:
            flat.append(value)
    return _PACK(*flat)


def read_rows(path: Path) -> AgentTable:
    """The records of a row log, as far as they are written. Raises ValueError for a file of another layout."""
    with path.open("rb") as fh:
        try:
            if npy.read_magic(fh) != (1, 0):
                raise ValueError("not a version 1.0 header")
            _, _, dtype = npy.read_array_header_1_0(fh)
        except ValueError as exc:
            raise ValueError(f"{path}: not a row log ({exc})") from exc
        if dtype != ROW_DTYPE:
            raise ValueError(f"{path}: records of another layout ({dtype}), expected {ROW_DTYPE}")
        body = fh.read()
    data = np.frombuffer(body, dtype=ROW_DTYPE, count=len(body) // ROW_DTYPE.itemsize)
    out: dict[str, np.ndarray] = {}
    for name, kind in SCHEMA:
        col = data[name]
        out[name] = (col.astype(str) if kind == "s" else col.astype(bool) if kind == "b" else
                     col.astype(int) if kind == "i" else col.copy())
    return AgentTable(**out)


class RowLog:
    """Rows to one agent's row log, buffered (the tick never waits on the disk); on close, its CSV (the file
    `write_table` writes for gcs sim too) and the row log removed."""

    BUFFER_BYTES = 1 << 16

    def __init__(self, run_dir: Path, agent_id: int) -> None:
        self.csv_path, self.path = agent_csv_path(run_dir, agent_id), agent_rows_path(run_dir, agent_id)
        run_dir.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] | None = self.path.open("wb", buffering=self.BUFFER_BYTES)
        npy.write_array_header_1_0(self._file, _HEADER)

    def write(self, row: AgentRow) -> None:
        if self._file is not None:
            self._file.write(pack_row(row))

    def close(self) -> None:
        if self._file is None:
            return
        self._file.close()
        self._file = None
        try:
            write_table(self.csv_path, read_rows(self.path))
        except (OSError, ValueError) as exc:  # the records stay readable where they are
            log.error("%s: no CSV written, the records stay in %s: %s", self.csv_path, self.path, exc)
            return
        self.path.unlink()
