"""Which in-neighbour estimates enter eq. 8 this tick: fresh ones with their weight w_ij; stale and
lost neighbours with weight 0. Pure bookkeeping (no clock, no I/O): the loop passes `now`, the
latest estimates and the ids whose liveliness token went away, and logs the events returned."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.bus.latest import Fresh
from gcs.bus.messages import ESTIMATE_A, ESTIMATE_F, ESTIMATE_P, ESTIMATE_V, ESTIMATE_VALUES, Estimate
from gcs.control.predictor import extrapolated, sample_age


@dataclass(frozen=True)
class NeighbourInputs:
    """The in-neighbours' estimates, one (K, 12) row each (p_hat, v_hat, a_hat, offset), their (K,) weights
    (0 = left out of eq. 8) and (K,) stamps. One array per agent, so a host stacks its agents' in one copy."""

    x: np.ndarray
    w: np.ndarray
    t: np.ndarray  # (K,) the senders' wall time of each estimate
    n_fresh: int

    @classmethod
    def of(cls, p_hat: np.ndarray, v_hat: np.ndarray, a_hat: np.ndarray, offset: np.ndarray, w: np.ndarray,
           t: np.ndarray, n_fresh: int) -> "NeighbourInputs":
        """From (K, 3) columns; a row's columns are ESTIMATE_P, _V, _A, _F (an estimate's wire order)."""
        return cls(np.concatenate([p_hat, v_hat, a_hat, offset], axis=-1), w, t, n_fresh)


@dataclass(frozen=True)
class ExtrapolationLimits:
    """How far the in-neighbours' estimates are carried to the receiver's tick (delay compensation; the default
    leaves them as they are). An estimate is stamped with the time it is valid for, one period after its sender's
    tick, so a receiver whose tick falls within that period uses it early: it is carried back, by at most
    `back_s` (one period). Taken as it is, it would put every hop ahead of the leader by half a period on
    average, 20-30 ms over square4's ring with the order-3 observer in `gcs up`."""

    back_s: float = 0.0
    covered_s: float = 0.0  # carried forward by at most this


def extrapolate_estimates(x: np.ndarray, t: np.ndarray, now_wall: np.ndarray | float, back_s: np.ndarray | float,
          covered_s: np.ndarray | float) -> np.ndarray:
    """(..., K, 12) estimate rows stamped t (..., K), each carried to now_wall by its age: the estimated leader
    moves at vhat and accelerates at ahat. One agent's rows, or a host's agents' stacked with (..., 1) limits."""
    age = sample_age(now_wall, t, back_s, covered_s)[..., None]
    out = x.copy()
    out[..., ESTIMATE_P], out[..., ESTIMATE_V] = extrapolated(x[..., ESTIMATE_P], x[..., ESTIMATE_V], x[..., ESTIMATE_A], age)
    return out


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
        x, w, t = np.zeros((k, ESTIMATE_VALUES)), np.zeros(k), np.zeros(k)
        n_fresh, events = 0, []
        for slot, (j, w_ij) in enumerate(sorted(self.weights.items())):
            if j in lost_ids:
                if j not in self.lost:
                    self.lost.add(j)
                    self.events += 1
                    events.append(f"neighbour {j} lost (liveliness token gone); left out of the observer")
                continue
            self.lost.discard(j)
            est = fresh.get(j)
            if est is not None and now - est.seen_at <= self.timeout_s:
                e, row = est.value, x[slot]
                row[ESTIMATE_P], row[ESTIMATE_V], row[ESTIMATE_A], row[ESTIMATE_F] = e.p_hat, e.v_hat, e.a_hat, e.offset
                w[slot], t[slot] = w_ij, e.t
                n_fresh += 1
                if j in self.stale:
                    self.stale.discard(j)
                    events.append(f"neighbour {j} is back")
            elif engaged and j not in self.stale:
                self.stale.add(j)
                self.events += 1
                events.append(f"neighbour {j}: no estimate for {self.timeout_s:.1f} s; left out of the observer")
        return NeighbourInputs(x, w, t, n_fresh), events
