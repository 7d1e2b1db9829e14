"""A Zenoh edge's impairment at the receiving agent: each decoded sample is held for its link delay (or
dropped) before the controller may see it. Filled from Zenoh's callback thread, released by the tick."""
from __future__ import annotations

import heapq
import threading
from typing import Callable, Generic, TypeVar

from .latest import Fresh

from .link_channel import Channel

T = TypeVar("T")
MAX_PENDING = 4096  # held samples per edge (a flood cannot grow it without bound: the oldest go first)


class DelayLine(Generic[T]):
    def __init__(self, channel: Channel, t_rel: Callable[[], float | None]) -> None:
        self.channel = channel
        self._t_rel = t_rel
        self._lock = threading.Lock()
        self._pending: list[tuple[float, int, Fresh[T]]] = []
        self._n = 0
        self._slot: Fresh[T] | None = None

    def push(self, fresh: Fresh[T]) -> None:
        fates = self.channel.fates(fresh.seen_at, self._t_rel())
        with self._lock:
            for t in fates:
                self._n += 1
                heapq.heappush(self._pending, (t, self._n, fresh))
            if len(self._pending) > MAX_PENDING:
                self._pending = heapq.nsmallest(MAX_PENDING // 2, self._pending)
                heapq.heapify(self._pending)

    def release(self, now: float) -> Fresh[T] | None:
        """The newest sample delivered by `now` (by when it was sent: a reordered old one never wins)."""
        with self._lock:
            while self._pending and self._pending[0][0] <= now:
                t, _, f = heapq.heappop(self._pending)
                if self._slot is None or f.count > self._slot.count:
                    self._slot = Fresh(f.value, t, f.count)
            return self._slot
