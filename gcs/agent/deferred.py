"""Work a control tick hands on to the slack before the next deadline: an agent's CSV row and its 10 Hz status
line, which no vehicle and no neighbour waits for. An agent alone runs it at the end of its tick; a host of
agents runs it once every agent's setpoint and estimate are out, while the next deadline is far enough away,
so a slow stretch of the machine postpones the records instead of the next tick. Nothing is dropped: what is
left waits for the next slack, and a backlog of `max_pending` items runs at once (memory stays bounded).

Each item runs in the context it was added in, so a hosted agent's log lines keep its tag (`HostedTag`).
"""
from __future__ import annotations

import contextvars
from collections import deque
from typing import Any, Callable

MAX_PENDING = 4096  # items (a host of 32 adds ~32 a tick: ~1.3 s of records)


class DeferredWork:
    def __init__(self, max_pending: int = MAX_PENDING) -> None:
        if max_pending < 1:
            raise ValueError("max_pending must be at least 1")
        self.max_pending = max_pending
        self._queue: deque[tuple[contextvars.Context, Callable[..., Any], tuple]] = deque()
        self.backlogged = 0  # items run at once because the queue was full

    def __len__(self) -> int:
        return len(self._queue)

    def add(self, fn: Callable[..., Any], *args: Any) -> None:
        """Queue fn(*args) (the oldest item runs now if the queue is full)."""
        if len(self._queue) >= self.max_pending:
            self.backlogged += 1
            self._run_one()
        self._queue.append((contextvars.copy_context(), fn, args))

    def run(self, now: Callable[[], float] | None = None, until: float | None = None) -> int:
        """Run queued items in order: all of them, or (with `now` and `until`) while now() < until; how many ran."""
        done = 0
        while self._queue and (until is None or now is None or now() < until):
            self._run_one()
            done += 1
        return done

    def _run_one(self) -> None:
        ctx, fn, args = self._queue.popleft()
        ctx.run(fn, *args)
