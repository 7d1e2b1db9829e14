"""Every message the vehicle can stream (one encoder table) and the per-message interval scheduler that
MAV_CMD_SET_MESSAGE_INTERVAL adjusts. Default rates are PX4's, per link mode (`gcs.mavlink.px4`). Sans-IO."""
from __future__ import annotations

import math
from typing import Collection

from gcs.mavlink.px4 import NORMAL_STREAM_RATES_HZ, ONBOARD_STREAM_RATES_HZ

from .sensors import SENSOR_ENCODERS
from .telemetry import CORE_ENCODERS, Encoder

ENCODERS: dict[int, Encoder] = {**CORE_ENCODERS, **SENSOR_ENCODERS}
MAX_RATE_HZ = 1000.0
LINK_MODES: dict[str, dict[int, float]] = {"onboard": ONBOARD_STREAM_RATES_HZ, "normal": NORMAL_STREAM_RATES_HZ}
assert all(set(rates) <= set(ENCODERS) for rates in LINK_MODES.values()), "a default stream without an encoder"


class StreamScheduler:
    """Per-message intervals on fixed deadlines (next += interval), resynchronised if far behind."""

    def __init__(self, now: float, rates_hz: dict[int, float] | None = None) -> None:
        self._defaults = dict(ONBOARD_STREAM_RATES_HZ if rates_hz is None else rates_hz)
        self._interval: dict[int, float] = {m: 1.0 / hz for m, hz in self._defaults.items()}
        self._next: dict[int, float] = {m: now for m in self._interval}
        self._soonest = now  # the earliest deadline in _next

    def set_interval(self, now: float, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: > 0 us interval, -1 disable, 0 default. False if unknown."""
        if msg_id not in ENCODERS or not math.isfinite(interval_us):
            return False
        if interval_us < 0 or (interval_us == 0 and msg_id not in self._defaults):
            self._interval.pop(msg_id, None)
            self._next.pop(msg_id, None)
        elif interval_us == 0:
            self._interval[msg_id], self._next[msg_id] = 1.0 / self._defaults[msg_id], now
        else:
            self._interval[msg_id], self._next[msg_id] = max(interval_us * 1e-6, 1.0 / MAX_RATE_HZ), now
        self._soonest = min(self._next.values(), default=math.inf)
        return True

    def interval_us(self, msg_id: int) -> int:
        """For MESSAGE_INTERVAL: the interval in us, -1 if disabled, 0 if not available."""
        if msg_id not in ENCODERS:
            return 0
        iv = self._interval.get(msg_id)
        return -1 if iv is None else round(iv * 1e6)

    def is_due(self, msg_id: int, now: float, early_s: float = 0.0) -> bool:
        """Whether `msg_id` would be due by `now + early_s` (nothing is taken)."""
        t = self._next.get(msg_id)
        return t is not None and t <= now + early_s

    def due(self, now: float, early_s: float = 0.0, among: Collection[int] | None = None) -> list[int]:
        """Streams due by `now + early_s` (of `among` only, if given; the others stay due): a loop that wakes every
        W seconds passes W / 2, so each message goes out at the wake nearest its deadline (not the next one: a
        10 ms stream on a 5 ms wake grid would otherwise flip between 5 and 15 ms intervals on the slightest
        jitter)."""
        limit = now + early_s
        if limit < self._soonest:  # most wakes: nothing due (a vehicle host asks 200 times a second per link)
            return []
        out = []
        for msg_id, t in self._next.items():
            if t <= limit and (among is None or msg_id in among):
                out.append(msg_id)
                iv = self._interval[msg_id]
                t += iv
                self._next[msg_id] = t if t > now - iv else now + iv
        self._soonest = min(self._next.values(), default=math.inf)
        return out
