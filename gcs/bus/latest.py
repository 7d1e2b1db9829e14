"""A latest-value channel on one Zenoh key: each sample is size-checked and decoded in Zenoh's callback
thread, and only a valid value replaces the slot; the control tick just picks the slot up.

A malformed or oversized sample is dropped and counted (and logged a few times, then only counted),
so no payload, however large or hostile, costs the tick more than reading one reference.
"""
from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Generic, Protocol, TypeVar

import zenoh

from gcs.errors import InputError

from .messages import MessageError

log = logging.getLogger(__name__)
T = TypeVar("T")
LOGGED_DROPS = 3  # the first few drops of a channel are logged; the rest are counted


@dataclass(frozen=True)
class Fresh(Generic[T]):
    """A decoded value, the local monotonic time it arrived, and its arrival count on this channel."""

    value: T
    seen_at: float
    count: int


class Hold(Protocol[T]):
    """Where valid samples wait before the reader sees them (a link emulator's delay line)."""

    def push(self, fresh: Fresh[T]) -> None: ...
    def release(self, now: float) -> Fresh[T] | None: ...


class SharedDecoding:
    """One decode per sample for all the subscribers of a key in one process: in a host of agents each estimate
    is heard by its co-hosted out-neighbours, and the pinned agents all hear the leader. A decoder is a pure
    function of the payload, so the last payload of each (key, decoder) and its value are kept, and another
    subscriber handed an equal payload gets the same value (decoded values are immutable). A payload that does
    not decode raises for every subscriber, so each drops and counts it as before."""

    def __init__(self) -> None:
        self._by_key: dict[tuple[str, Callable[[bytes], Any]], Callable[[bytes], Any]] = {}

    def of(self, key: str, decode: Callable[[bytes], T]) -> Callable[[bytes], T]:
        return self._by_key.setdefault((key, decode), lru_cache(maxsize=1)(decode))


class Latest(Generic[T]):
    def __init__(self, session: zenoh.Session, key: str, decode: Callable[[bytes], T], max_bytes: int,
                 clock: Callable[[], float] = time.monotonic, hold: Hold[T] | None = None, direct: bool = False) -> None:
        """`direct`: decode in Zenoh's receiving thread (in arrival order with every other sample of the link,
        as lockstep needs) instead of handing each sample to zenoh-python's own callback thread: a third less
        CPU for a host of 16 agents (bench/bench_scale.py). The callback only size-checks and decodes."""
        self.key = key
        self._decode, self._max_bytes, self._clock = decode, max_bytes, clock
        self._hold = hold
        self._slot: Fresh[T] | None = None
        self._taken = 0
        self.count = 0
        self.dropped = 0
        self.closed = False
        handler = zenoh.handlers.Callback(self._on_sample, indirect=False) if direct else self._on_sample
        self._sub = session.declare_subscriber(key, handler)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        if self.closed:
            return
        size = len(sample.payload)
        try:
            if size > self._max_bytes:
                raise MessageError(f"{size} bytes, more than the {self._max_bytes} this key carries")
            value = self._decode(sample.payload.to_bytes())
        except (MessageError, InputError, ValueError, TypeError, OverflowError, RecursionError) as exc:
            self.dropped += 1
            if self.dropped <= LOGGED_DROPS:
                log.warning("dropped a sample on %s: %s%s", self.key, str(exc)[:200],
                            " (further drops are only counted)" if self.dropped == LOGGED_DROPS else "")
            return
        self.count += 1
        fresh = Fresh(value, self._clock(), self.count)
        if self._hold is not None:
            self._hold.push(fresh)
        else:
            self._slot = fresh  # one reference assignment: atomic for the reader

    def latest(self) -> Fresh[T] | None:
        if self._hold is not None:
            self._slot = self._hold.release(self._clock())
        return self._slot

    def take_new(self) -> Fresh[T] | None:
        """The latest value if it arrived since the last take, else None."""
        slot = self.latest()
        if slot is None or slot.count == self._taken:
            return None
        self._taken = slot.count
        return slot

    def close(self) -> None:
        self.closed = True
        self._sub.undeclare()


class ValidBy(Generic[T]):
    """Lockstep's hold for estimates: a sample is seen once the reader's (simulated) wall clock reaches the time
    it is stamped valid for. Agents tick at the same instants; an estimate made at T is stamped T + dt, so every
    reader at T sees the one made at T - dt, whichever of the two processes ran first."""

    TOLERANCE_S = 1e-4  # well below a control period, well above the rounding of epoch-based wall times

    def __init__(self, wall: Callable[[], float], stamp: Callable[[T], float], keep: int = 4) -> None:
        self._wall, self._stamp = wall, stamp
        self._recent: deque[Fresh[T]] = deque(maxlen=keep)
        self._lock = threading.Lock()
        self._slot: Fresh[T] | None = None

    def push(self, fresh: Fresh[T]) -> None:
        with self._lock:
            self._recent.append(fresh)

    def release(self, now: float) -> Fresh[T] | None:
        by = self._wall() + self.TOLERANCE_S
        with self._lock:
            for f in reversed(self._recent):
                if self._stamp(f.value) <= by:
                    if self._slot is None or f.count > self._slot.count:
                        self._slot = f
                    break
            return self._slot
