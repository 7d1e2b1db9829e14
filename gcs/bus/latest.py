"""A latest-value channel on one Zenoh key: each sample is size-checked and decoded in Zenoh's callback
thread, and only a valid value replaces the slot; the control tick just picks the slot up.

A malformed or oversized sample is dropped and counted (and logged a few times, then only counted),
so no payload, however large or hostile, costs the tick more than reading one reference.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable, Generic, Protocol, TypeVar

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


class Latest(Generic[T]):
    def __init__(self, session: zenoh.Session, key: str, decode: Callable[[bytes], T], max_bytes: int,
                 clock: Callable[[], float] = time.monotonic, hold: Hold[T] | None = None) -> None:
        self.key = key
        self._decode, self._max_bytes, self._clock = decode, max_bytes, clock
        self._hold = hold
        self._slot: Fresh[T] | None = None
        self._taken = 0
        self.count = 0
        self.dropped = 0
        self.closed = False
        self._sub = session.declare_subscriber(key, self._on_sample)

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
