"""What an agent tells, as one part: its CSV row every tick (`Recorder`), its loop statistics (`LoopStats`) and
its status line on the bus every STATUS_EVERY_TICKS ticks, all handed to the slack after the tick
(`deferred.py`). The part is fed an explicit `StatusSnapshot` of the agent, never the agent itself."""
from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gcs.bus.messages import AgentStatus
from gcs.runtime import WARNINGS
from gcs.scenario.records import AgentRow, RowWriter, agent_csv_path, write_facts

from .deferred import DeferredWork

log = logging.getLogger(__name__)

STATUS_EVERY_TICKS = 10
STATS_WINDOW = 360_000  # samples kept (an hour at 100 Hz)
RECENT_TICKS = 100  # the status line's loop figures
TOP_WARNINGS = 8  # kinds of warning a status line carries (it stays small)


@dataclass(frozen=True, kw_only=True)
class StatusSnapshot:
    """The agent's state a status line reports, read at one instant (see `Agent.status_snapshot`)."""

    tx_seq: int
    phase: str
    mode: str
    armed: bool
    p: list[float]
    v: list[float]
    p_hat: list[float]
    engaged_wall: float | None
    stale_neighbours: list[int]
    dropped: int
    topology_version: int
    rtt_s: float | None
    outages: int
    failure: str | None
    vehicle_said: str
    gate: str


@dataclass
class LoopStats:
    """Tick periods and state ages, bounded, summarised for agent_<i>.json."""

    periods_ms: deque[float] = field(default_factory=lambda: deque(maxlen=STATS_WINDOW))
    state_age_ms: deque[float] = field(default_factory=lambda: deque(maxlen=STATS_WINDOW))

    def recent(self) -> tuple[float, float]:
        """(loop Hz, period p99 ms) over the last ticks."""
        recent = list(islice(reversed(self.periods_ms), RECENT_TICKS))  # not a copy of the whole window
        if not recent:
            return 0.0, 0.0
        return 1000.0 * len(recent) / math.fsum(recent), percentile(recent, 99.0)

    def summary(self) -> dict[str, float]:
        per = np.array(list(self.periods_ms) or [np.nan])
        age = np.array(list(self.state_age_ms) or [np.nan])
        mean = np.nanmean(per) if np.any(np.isfinite(per)) else np.nan
        return {
            "loop_hz": float(1000.0 / mean) if np.isfinite(mean) else 0.0,
            "loop_period_p50_ms": float(np.nanpercentile(per, 50)) if np.isfinite(mean) else float("nan"),
            "loop_period_p99_ms": float(np.nanpercentile(per, 99)) if np.isfinite(mean) else float("nan"),
            "state_age_p50_ms": float(np.nanpercentile(age, 50)) if np.any(np.isfinite(age)) else float("nan"),
            "state_age_p99_ms": float(np.nanpercentile(age, 99)) if np.any(np.isfinite(age)) else float("nan"),
        }


def percentile(values: list[float], q: float) -> float:
    """numpy's default (linear) percentile of a short list, without numpy's per-call cost."""
    s = sorted(values)
    pos = (len(s) - 1) * q / 100.0
    lo = int(pos)
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


class Recorder:
    """The per-agent time series (CSV, one row per tick) and run facts (JSON) in the run directory; writes
    nothing when the agent runs without a run directory."""

    def __init__(self, run_dir: Path | None, agent_id: int) -> None:
        self._run_dir, self._id = run_dir, agent_id
        self._rows = RowWriter(agent_csv_path(run_dir, agent_id)) if run_dir is not None else None

    def row(self, row: AgentRow) -> None:
        if self._rows is not None:
            self._rows.write(row)

    def facts(self, facts: dict[str, Any]) -> None:
        if self._run_dir is None:
            return
        if self._rows is not None:
            facts = {**facts, "records": {"rows": self._rows.rows, "lost": self._rows.lost,
                                          "problem": self._rows.problem}}
        try:
            write_facts(self._run_dir, self._id, facts)
        except OSError as exc:  # a full disk: the flight is over and landed; say it, do not crash
            log.error("agent %d: its facts could not be written to %s: %s", self._id, self._run_dir,
                      exc.strerror or exc)

    @property
    def problem(self) -> str | None:
        return self._rows.problem if self._rows is not None else None

    def close(self) -> None:
        if self._rows is not None:
            self._rows.close()


class AgentReports:
    """One agent's records and status lines. `snapshot` reads the agent when a status line is made (in the
    slack, so it reports the latest completed tick); `publish` puts the line on the bus. A host hands its
    agents its own `deferred` so their reports wait for the host's slack (see host.py)."""

    def __init__(self, *, agent_id: int, recorder: Recorder, snapshot: Callable[[], StatusSnapshot],
                 publish: Callable[[AgentStatus], None]) -> None:
        self.agent_id, self.rec, self._snapshot, self._publish = agent_id, recorder, snapshot, publish
        self.stats = LoopStats()
        self.deferred = DeferredWork()
        self.queued = False  # a status line waits in the slack (one at a time: a backlog never bursts stale copies)
        self._t_wall, self._gain_scale = 0.0, 1.0  # the latest completed tick's, for the next status line

    def after_tick(self, *, tick_number: int, t_wall: float, gain_scale: float, row: AgentRow) -> None:
        """A tick's record, and every STATUS_EVERY_TICKS its status line, to the slack: no vehicle and no
        neighbour waits for them. The row holds this tick's values (immutable)."""
        self._t_wall, self._gain_scale = t_wall, gain_scale
        if (tick_number + self.agent_id) % STATUS_EVERY_TICKS == 0 and not self.queued:  # hosted agents take turns
            self.queued = True
            self.deferred.add(self._publish_queued)
        self.deferred.add(self.rec.row, row)

    def _publish_queued(self) -> None:
        self.queued = False
        self._publish(self.status(self._t_wall, self._gain_scale))

    def publish_now(self, t_wall: float) -> None:
        """A status line at once (waiting for the gate, and the last one of the flight)."""
        self._publish(self.status(t_wall, 1.0))

    def status(self, t_wall: float, gain_scale: float) -> AgentStatus:
        s = self._snapshot()
        hz, p99 = self.stats.recent()
        return AgentStatus(
            seq=s.tx_seq, t=t_wall, phase=s.phase, mode=s.mode, armed=s.armed, p=s.p, v=s.v, p_hat=s.p_hat,
            engaged_t=s.engaged_wall, loop_hz=hz, loop_period_p99_ms=p99, stale_neighbours=s.stale_neighbours,
            dropped=s.dropped, topology_version=s.topology_version,
            rtt_ms=None if s.rtt_s is None else s.rtt_s * 1e3, gain_scale=gain_scale, outages=s.outages,
            warnings=most_frequent(WARNINGS.counts()), failure=s.failure, said=s.vehicle_said, gate=s.gate)


def most_frequent(counts: dict[str, int], n: int = TOP_WARNINGS) -> dict[str, int]:
    """The `n` most frequent kinds."""
    return dict(sorted(counts.items(), key=lambda kv: -kv[1])[:n])
