"""Which in-neighbour estimates enter eq. 8 this tick: fresh ones with their weight w_ij; stale and
lost neighbours with weight 0. Pure bookkeeping (no clock, no I/O): the loop passes `now`, the
latest estimates and the ids whose liveliness token went away, and logs the events returned."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.bus.latest import Fresh
from gcs.bus.messages import Estimate


@dataclass(frozen=True)
class NeighbourInputs:
    """(K, 3) estimates and slots of the in-neighbours, (K,) weights (0 = left out of eq. 8)."""

    p_hat: np.ndarray
    v_hat: np.ndarray
    a_hat: np.ndarray
    offset: np.ndarray
    w: np.ndarray
    t: np.ndarray  # (K,) the senders' wall time of each estimate
    n_fresh: int


@dataclass
class NeighbourTable:
    weights: dict[int, float]  # {neighbour id: w_ij}
    timeout_s: float
    stale: set[int] = field(default_factory=set)
    lost: set[int] = field(default_factory=set)
    events: int = 0  # stale or lost episodes

    def set_weights(self, weights: dict[int, float]) -> None:
        """A new topology: former neighbours are no longer reported."""
        self.weights = dict(weights)
        self.stale &= set(weights)
        self.lost &= set(weights)

    @property
    def reported(self) -> list[int]:
        return sorted(self.stale | self.lost)

    def inputs(self, now: float, fresh: dict[int, Fresh[Estimate] | None], lost_ids: set[int],
               engaged: bool) -> tuple[NeighbourInputs, list[str]]:
        """This tick's eq. 8 inputs, and what changed (for the log)."""
        k = max(1, len(self.weights))
        p, v, a, f, w, t = (np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(k),
                            np.zeros(k))
        n_fresh, said = 0, []
        for slot, (j, w_ij) in enumerate(sorted(self.weights.items())):
            if j in lost_ids:
                if j not in self.lost:
                    self.lost.add(j)
                    self.events += 1
                    said.append(f"neighbour {j} lost (liveliness token gone); left out of the observer")
                continue
            self.lost.discard(j)
            est = fresh.get(j)
            if est is not None and now - est.seen_at <= self.timeout_s:
                e = est.value
                p[slot], v[slot], a[slot], f[slot], w[slot], t[slot] = e.p_hat, e.v_hat, e.a_hat, e.offset, w_ij, e.t
                n_fresh += 1
                if j in self.stale:
                    self.stale.discard(j)
                    said.append(f"neighbour {j} is back")
            elif engaged and j not in self.stale:
                self.stale.add(j)
                self.events += 1
                said.append(f"neighbour {j}: no estimate for {self.timeout_s:.1f} s; left out of the observer")
        return NeighbourInputs(p, v, a, f, w, t, n_fresh), said
