"""Link emulation, one direction of one link: the fate of each message (lost, or delivered once or twice, when), drawn
from the link's `Impairment` with a seeded generator. Pure: times are passed in, nothing is read."""
from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

from gcs.scenario.impairments import Impairment

MS = 1e-3


def link_seed(seed: int, *identity: object) -> np.random.Generator:
    """A generator for one link direction, from the scenario's seed and the link's identity (stable across runs)."""
    return np.random.default_rng([seed, zlib.crc32(repr(identity).encode())])


@dataclass
class ChannelStats:
    sent: int = 0
    lost: int = 0
    blacked_out: int = 0
    duplicated: int = 0
    reordered: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


class Channel:
    def __init__(self, impairment: Impairment, rng: np.random.Generator) -> None:
        self.imp = impairment
        self.rng = rng
        self.in_burst = False
        self.stats = ChannelStats()

    def _delay(self) -> float:
        imp = self.imp
        d = imp.delay_ms
        if imp.jitter_ms:
            d += (self.rng.normal(0.0, imp.jitter_ms) if imp.jitter == "normal"
                  else self.rng.uniform(-imp.jitter_ms, imp.jitter_ms))
        return max(0.0, d) * MS

    def _lost(self) -> bool:
        imp = self.imp
        loss = imp.loss
        if imp.burst is not None:
            flip = imp.burst.p_leave if self.in_burst else imp.burst.p_enter
            if self.rng.random() < flip:
                self.in_burst = not self.in_burst
            if self.in_burst:
                loss = imp.burst.loss_in_burst
        return bool(loss) and self.rng.random() < loss

    def blacked_out(self, t_rel: float | None) -> bool:
        return t_rel is not None and any(b.covers(t_rel) for b in self.imp.blackouts)

    def fates(self, t_send: float, t_rel: float | None = None) -> list[float]:
        """Delivery times of a message sent at t_send (empty: it is lost). `t_rel`: time since the
        synchronised start (None before it: no blackouts)."""
        self.stats.sent += 1
        if self.blacked_out(t_rel):
            self.stats.blacked_out += 1
            return []
        if self._lost():
            self.stats.lost += 1
            return []
        t = t_send + self._delay()
        if self.imp.reorder and self.rng.random() < self.imp.reorder:
            t += self.imp.delay_ms * MS + MS  # held back: overtaken by the next ones
            self.stats.reordered += 1
        out = [t]
        if self.imp.duplicate and self.rng.random() < self.imp.duplicate:
            out.append(t_send + self._delay())
            self.stats.duplicated += 1
        return out
