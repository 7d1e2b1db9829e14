"""Per-agent time series (CSV) and run facts (JSON) in the run directory."""
from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import IO, Any

import numpy as np

COLUMNS = (
    ["t_wall", "phase", "mode", "armed", "engaged"]
    + [f"{n}_{c}" for n in ("p", "v", "p_hat", "v_hat") for c in "xyz"]
    + ["eta_phi", "eta_theta", "eta_psi", "eta_d_phi", "eta_d_theta", "eta_d_psi", "thrust"]
    + ["state_age_ms", "period_ms", "n_neighbours_fresh", "leader_fresh"]
)


def agent_csv_path(run_dir: Path, agent_id: int) -> Path:
    return run_dir / f"agent_{agent_id}.csv"


def agent_json_path(run_dir: Path, agent_id: int) -> Path:
    return run_dir / f"agent_{agent_id}.json"


class Recorder:
    def __init__(self, run_dir: Path | None, agent_id: int) -> None:
        self._file: IO[str] | None = None
        self._run_dir, self._id = run_dir, agent_id
        if run_dir is not None:
            run_dir.mkdir(parents=True, exist_ok=True)
            self._file = agent_csv_path(run_dir, agent_id).open("w", newline="", buffering=1 << 16)
            self._writer = csv.writer(self._file)
            self._writer.writerow(COLUMNS)

    def row(self, values: list[Any]) -> None:
        if self._file is not None:
            self._writer.writerow([_fmt(v) for v in values])

    def facts(self, facts: dict[str, Any]) -> None:
        if self._run_dir is not None:
            agent_json_path(self._run_dir, self._id).write_text(json.dumps(facts, indent=2))

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def _fmt(v: Any) -> Any:
    if isinstance(v, float):
        return "nan" if not np.isfinite(v) else f"{v:.6f}"
    return v


def read_agent_csv(path: Path) -> dict[str, np.ndarray]:
    """Numeric columns as float arrays, text columns as str arrays."""
    with path.open() as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for k, name in enumerate(header):
        col = [r[k] for r in body]
        try:
            out[name] = np.array(col, dtype=float)
        except ValueError:
            out[name] = np.array(col, dtype=str)
    return out
