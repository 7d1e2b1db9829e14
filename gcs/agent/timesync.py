"""PX4's TIMESYNC protocol from the ground side: clock offset and round-trip time to the vehicle.

We ask with tc1 = 0, ts1 = our time (ns); PX4 answers tc1 = its boot time (ns), ts1 = our stamp. One
reply gives rtt = now - ts1 and offset = tc1 - (ts1 + now) / 2 (vehicle minus local, exact when the link
is symmetric). Filtered against jitter and loss: the offset of the fastest round trip in a sliding
window (its queueing error is the smallest, as NTP does), the round-trip time as the window's median
(what a message typically takes). PX4's own requests (tc1 = 0 from the vehicle) are answered, as MAVROS
and MAVSDK do. Pure: times come in as arguments.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

NS_PER_S = 1_000_000_000
NS_PER_MS = 1_000_000
WINDOW = 32  # replies kept
REQUEST_PERIOD_S = 0.2
MAX_RTT_S = 2.0  # a reply slower than this is not a round trip of this link (or a replayed stamp)


@dataclass
class TimeSync:
    samples: deque = field(default_factory=lambda: deque(maxlen=WINDOW))  # (rtt_ns, offset_ns)
    rtts_ms: list[float] = field(default_factory=list)  # every accepted round trip, for the summary
    last_request_s: float = -np.inf
    offset_ns: int | None = None
    rtt_s: float | None = None
    rejected: int = 0

    def due(self, now_s: float) -> bool:
        if now_s - self.last_request_s >= REQUEST_PERIOD_S:
            self.last_request_s = now_s
            return True
        return False

    def on_reply(self, tc1: int, ts1: int, now_s: float) -> None:
        now_ns = int(now_s * NS_PER_S)
        rtt = now_ns - ts1
        if not 0 <= rtt <= MAX_RTT_S * NS_PER_S or tc1 <= 0:
            self.rejected += 1
            return
        self.samples.append((rtt, tc1 - (ts1 + now_ns) // 2))
        self.rtts_ms.append(rtt / NS_PER_MS)
        rtt_min, self.offset_ns = min(self.samples)
        self.rtt_s = float(np.median([r for r, _ in self.samples])) / NS_PER_S

    @property
    def synced(self) -> bool:
        return self.offset_ns is not None

    def local_time(self, time_boot_ms: int) -> float | None:
        """The local (monotonic) time at which the vehicle's time_boot_ms was stamped."""
        if self.offset_ns is None:
            return None
        return (time_boot_ms * NS_PER_MS - self.offset_ns) / NS_PER_S

    def summary(self) -> dict[str, float | None]:
        r = np.array(self.rtts_ms) if self.rtts_ms else None
        return {"rtt_p50_ms": float(np.percentile(r, 50)) if r is not None else None,
                "rtt_p99_ms": float(np.percentile(r, 99)) if r is not None else None,
                "timesync_replies": len(self.rtts_ms), "timesync_rejected": self.rejected}
