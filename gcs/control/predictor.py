"""Link-delay compensation (beyond the paper): predict the vehicle's state to the instant a new setpoint
will take effect, from the latest (delayed) sample and the setpoints already sent and not yet applied,
in the spirit of a Smith predictor. The observer and the position TSMC then run on the prediction.

Model (per world axis, ENU). The position TSMC commands a force u_p (eq. 15); eq. 2 gives the commanded
acceleration a = u_p / m - g e3 - J v / m. Vertically the vehicle realises it at once (collective thrust);
horizontally it tilts through the attitude loop, whose reference passes the critically damped command
filter (natural frequency w, `CommandFilterParams`), so the realised horizontal acceleration x obeys
  x'' + 2 w x' + w^2 x = w^2 a,     p'' = x.
Over an interval of constant command a this is solved exactly (`_segment`); a command sent at local time
tau takes effect at tau + d_up. The filter state (x, x') at the sample time is carried from tick to tick
(`advance`), so only the interval from the sample to the effect time is predicted (`predict`).

Pure and written over components (floats for one agent, arrays for a batch, see `numerics`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

from .numerics import V3, Num

class Command(NamedTuple):
    t_apply: float  # local time the vehicle applies it (sent time + uplink delay), s
    accel: V3  # commanded acceleration (m/s^2, world ENU), eq. 2 from u_p


class FilterState(NamedTuple):
    """The realised horizontal acceleration x and its rate x' (x and y axes), at time t."""

    t: float
    x: tuple[Num, Num]
    xd: tuple[Num, Num]


@dataclass(frozen=True)
class PredictorParams:
    bandwidth_rad_s: float  # w: the vehicle's attitude command filter (control notes: 50 rad/s)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.bandwidth_rad_s) and self.bandwidth_rad_s > 0):
            raise ValueError(f"predictor bandwidth must be a finite number > 0, got {self.bandwidth_rad_s}")


def commanded_accel_c(force_n: V3, v: V3, mass_kg: float, drag: tuple[float, float, float],
                      gravity: float) -> V3:
    """eq. 2: a = (u_p - J v) / m - g e3."""
    return ((force_n[0] - drag[0] * v[0]) / mass_kg, (force_n[1] - drag[1] * v[1]) / mass_kg,
            (force_n[2] - drag[2] * v[2]) / mass_kg - gravity)


def _segment(p: Num, v: Num, x: Num, xd: Num, a: Num, h: float, w: float) -> tuple[Num, Num, Num, Num]:
    """Exact solution over h with constant command a: e = x - a, e = (A + B t) exp(-w t)."""
    big_e = math.exp(-w * h)
    e0 = x - a
    big_b = xd + w * e0
    one_e = 1.0 - big_e
    int_e = e0 * one_e / w + big_b * (one_e / (w * w) - h * big_e / w)  # integral of e over [0, h]
    tail = h - one_e / w
    int2_e = (e0 / w) * tail + (big_b / (w * w)) * tail - (big_b / w) * (one_e / (w * w) - h * big_e / w)
    p_n = p + v * h + 0.5 * a * h * h + int2_e
    v_n = v + a * h + int_e
    x_n = a + (e0 + big_b * h) * big_e
    xd_n = (xd - w * big_b * h) * big_e
    return p_n, v_n, x_n, xd_n


def _in_effect(commands: Sequence[Command], t: float) -> int:
    """Index of the command in effect at t (the last applied at or before t), or -1."""
    k = -1
    for i, c in enumerate(commands):
        if c.t_apply <= t:
            k = i
        else:
            break
    return k


def _walk(p: V3, v: V3, f: FilterState, t1: float, commands: Sequence[Command], w: float
          ) -> tuple[V3, V3, FilterState]:
    """Propagate (p, v, filter) from f.t to t1 through the commands' constant pieces."""
    px, py, pz = p
    vx, vy, vz = v
    (xx, xy), (dx, dy) = f.x, f.xd
    t = f.t
    k = _in_effect(commands, t)
    while t < t1:
        t_next = min(t1, commands[k + 1].t_apply) if k + 1 < len(commands) else t1
        h = t_next - t
        ax, ay, az = commands[k].accel if k >= 0 else (0.0, 0.0, 0.0)
        px, vx, xx, dx = _segment(px, vx, xx, dx, ax, h, w)
        py, vy, xy, dy = _segment(py, vy, xy, dy, ay, h, w)
        pz, vz = pz + vz * h + 0.5 * az * h * h, vz + az * h  # vertically the thrust acts at once
        t = t_next
        while k + 1 < len(commands) and commands[k + 1].t_apply <= t:
            k += 1
    return (px, py, pz), (vx, vy, vz), FilterState(t1, (xx, xy), (dx, dy))


def advance(f: FilterState, t1: float, commands: Sequence[Command], params: PredictorParams) -> FilterState:
    """The filter state at t1 >= f.t (the next sample's time), driven by the commands applied meanwhile."""
    if t1 <= f.t:
        return f
    _, _, out = _walk((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), f, t1, commands, params.bandwidth_rad_s)
    return out


def predict(p: V3, v: V3, f: FilterState, t_effect: float, commands: Sequence[Command],
            params: PredictorParams) -> tuple[V3, V3]:
    """(p, v) at t_effect from the sample (p, v) taken at f.t, with the filter state f at that time."""
    if t_effect <= f.t:
        return p, v
    p1, v1, _ = _walk(p, v, f, t_effect, commands, params.bandwidth_rad_s)
    return p1, v1


def at_rest(t: float) -> FilterState:
    return FilterState(t, (0.0, 0.0), (0.0, 0.0))


def gain_scale(horizon_s: float, covered_s: float, floor: float) -> float:
    """Graceful degradation: beyond the horizon the prediction covers, scale the position gains by
    covered / horizon (bandwidth x delay stays constant), never below `floor`."""
    if horizon_s <= covered_s:
        return 1.0
    return max(floor, covered_s / horizon_s)


def extrapolated(p: Num, v: Num, a: Num, age: Num) -> tuple[Num, Num]:
    """A sample (p, v) carried by `age` (s; < 0 carries it back) at its constant acceleration a: how the leader's
    sample moves along u0 (eq. 5) and a neighbour's estimate along its ahat. Any shape that broadcasts."""
    a_age = a * age
    return p + v * age + 0.5 * a_age * age, v + a_age


def sample_age(now: Num, stamp: Num, back_s: Num, covered_s: Num) -> Num:
    """How far a sample stamped `stamp` is carried at `now`: forward by at most `covered_s`, back (a sample
    stamped for a time still ahead) by at most `back_s`; (0, 0) leaves it where it is."""
    return np.minimum(np.maximum(now - stamp, -back_s), covered_s)
