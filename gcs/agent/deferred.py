"""Work a control tick hands on to the slack before the next deadline: an agent's CSV row and its 10 Hz status
line, which no vehicle and no neighbour waits for. An agent alone runs it at the end of its tick; a host of
agents runs it once every agent's setpoint and estimate are out, while the next deadline is far enough away,
so a slow stretch of the machine postpones the records instead of the next tick. Nothing is dropped: what is
left waits for the next slack, and beyond `max_pending` waiting items the host runs the oldest ones after the
setpoints anyway (memory stays bounded). On the way out (`drain`) every item runs, even after an error.

Each item runs in the context it was added in, so a hosted agent's log lines keep its tag (`HostedTag`).
"""
from __future__ import annotations

import contextvars
import logging
from collections import deque
from typing import Any, Callable

log = logging.getLogger(__name__)

MAX_PENDING = 4096  # items (a host of 32 adds ~35 a tick: ~1.2 s of records)


class DeferredWork:
    def __init__(self, max_pending: int = MAX_PENDING) -> None:
        if max_pending < 1:
            raise ValueError("max_pending must be at least 1")
        self.max_pending = max_pending
        self._queue: deque[tuple[contextvars.Context, Callable[..., Any], tuple]] = deque()
        self.backlogged = 0  # items run past their slack because more than max_pending waited

    def __len__(self) -> int:
        return len(self._queue)

    def add(self, fn: Callable[..., Any], *args: Any) -> None:
        """Queue fn(*args); it runs at the next `run` that has time for it."""
        self._queue.append((contextvars.copy_context(), fn, args))

    def run(self, now: Callable[[], float] | None = None, until: float | None = None) -> int:
        """Run queued items in order: all of them, or (`now` and `until` both given) those that start before
        until, and then as many more as keep at most `max_pending` waiting. How many ran."""
        if (now is None) != (until is None):
            raise ValueError("give both now and until, or neither")
        done = 0
        while self._queue and (until is None or now() < until):  # type: ignore[misc]
            self._run_one()
            done += 1
        while len(self._queue) > self.max_pending:
            self.backlogged += 1
            self._run_one()
            done += 1
        return done

    def drain(self) -> int:
        """Every queued item, each error logged and the next item run (what stops a flight must not lose the
        records before it); how many ran."""
        done = 0
        while self._queue:
            try:
                self._run_one()
            except Exception:  # noqa: BLE001 - logged, and the remaining records still written
                log.exception("a deferred record or status line failed")
            done += 1
        return done

    def _run_one(self) -> None:
        ctx, fn, args = self._queue.popleft()
        ctx.run(fn, *args)
