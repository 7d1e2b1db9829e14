"""Loop statistics of an agent: tick periods and state ages, bounded, summarised for agent_<i>.json."""
from __future__ import annotations

import math
from collections import deque
from itertools import islice
from dataclasses import dataclass, field

import numpy as np

STATS_WINDOW = 360_000  # samples kept (an hour at 100 Hz)
RECENT_TICKS = 100  # the status line's loop figures


@dataclass
class LoopStats:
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
