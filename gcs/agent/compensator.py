"""Link-delay compensation in the agent (docs/control.md, "link-delay compensation"): the vehicle's state predicted to
the instant the next setpoint takes effect (`gcs.control.predictor`), the leader's and the neighbours'
samples carried forward by their age, and the position gains lowered when the delay is beyond what the
prediction covers. With `control.delay_compensation.enabled: false` every input passes unchanged.

Times: the vehicle's sample time comes from its time_boot_ms through TIMESYNC's offset; a setpoint sent
now takes effect half a (median) round trip later.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from gcs.bus.messages import LeaderState
from gcs.control.numerics import split3
from gcs.control.predictor import Command, FilterState, PredictorParams, advance, at_rest, extrapolated, gain_scale, predict
from gcs.control.predictor import commanded_accel_c, sample_age
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains
from gcs.scenario.model import DelayCompensation, VehicleSpec

from .neighbours import ExtrapolationLimits

MAX_COMMANDS = 512  # setpoints remembered (5 s at 100 Hz: far beyond any horizon we predict over)


@dataclass(frozen=True)
class Compensated:
    p: np.ndarray
    v: np.ndarray
    horizon_s: float  # from the sample to the effect of this tick's setpoint (0: no prediction)
    lead_s: float  # from now to that effect (the reference is carried there too)
    gain_scale: float  # 1: nominal gains


class Compensator:
    def __init__(self, spec: DelayCompensation, model: QuadrotorParams, period_s: float = 0.0) -> None:
        """`period_s`: the control period, by which a neighbour's estimate may be early (see `neighbours.ExtrapolationLimits`)."""
        self.spec, self.model = spec, model
        self.params = PredictorParams(spec.bandwidth_rad_s)
        self.commands: deque[Command] = deque(maxlen=MAX_COMMANDS)
        self.filter: FilterState | None = None
        self.horizons_ms: deque[float] = deque(maxlen=360_000)
        self.degraded_ticks = 0
        # how far the neighbours' estimates are carried to this agent's tick (see `neighbours.extrapolate_estimates`)
        self.extrapolation = ExtrapolationLimits(period_s, spec.covered_s) if spec.enabled else ExtrapolationLimits()

    @classmethod
    def for_vehicle(cls, spec: DelayCompensation, vehicle: VehicleSpec, period_s: float) -> "Compensator":
        """The predictor's bandwidth defaults to the vehicle's attitude command filter."""
        if spec.bandwidth_rad_s is None:
            spec = replace(spec, bandwidth_rad_s=vehicle.command_filter.natural_freq_rad_s)
        return cls(spec, vehicle.model, period_s)

    def own_state(self, p_s: np.ndarray, v_s: np.ndarray, t_sample: float | None, now: float,
                  uplink_s: float) -> Compensated:
        """The vehicle's (p, v) at the effect time of this tick's setpoint, from the sample (p_s, v_s)
        the vehicle took at t_sample (local time; None: unknown, no prediction)."""
        if not self.spec.enabled or t_sample is None:
            return Compensated(p_s, v_s, 0.0, 0.0, 1.0)
        lead = uplink_s
        t_effect = now + lead
        if self.filter is None:
            self.filter = at_rest(t_sample)
        self.filter = advance(self.filter, t_sample, self.commands, self.params)
        while len(self.commands) > 1 and self.commands[1].t_apply <= t_sample:
            self.commands.popleft()  # applied before the sample: already in the measurement
        p, v = predict(split3(p_s), split3(v_s), self.filter, t_effect, self.commands, self.params)
        horizon = max(0.0, t_effect - t_sample)
        self.horizons_ms.append(horizon * 1e3)
        scale = gain_scale(horizon, self.spec.covered_s, self.spec.gain_floor)
        self.degraded_ticks += scale < 1.0
        return Compensated(np.array(p), np.array(v), horizon, lead, scale)

    def sent(self, now: float, uplink_s: float, force_n: np.ndarray, v: np.ndarray) -> None:
        """A setpoint left now: it acts from now + the uplink delay (eq. 2 gives its acceleration)."""
        if not self.spec.enabled:
            return
        m = self.model
        accel = commanded_accel_c(split3(force_n), split3(v), m.mass_kg, m.drag_ns_per_m, m.gravity_mps2)
        self.commands.append(Command(now + uplink_s, accel))

    def leader(self, ls: LeaderState, now_wall: float) -> tuple[np.ndarray, np.ndarray]:
        """(p0, v0) carried forward by the sample's age along u0 (eq. 5)."""
        return self.leader_at(ls.p, ls.v, ls.u, ls.t, now_wall)

    def leader_at(self, p0: np.ndarray, v0: np.ndarray, u0: np.ndarray, stamp: float,
                  now_wall: float) -> tuple[np.ndarray, np.ndarray]:
        """The same for a leader sample (p0, v0, u0) taken at wall time `stamp` (gcs sim keeps its own)."""
        if not self.spec.enabled:
            return p0, v0
        return extrapolated(p0, v0, u0, float(sample_age(now_wall, stamp, 0.0, self.spec.covered_s)))

    @staticmethod
    def scaled(gains: TsmcGains, scale: float) -> TsmcGains:
        """Graceful degradation: slower position gains (alpha, k1, k2) beyond the covered delay."""
        return gains if scale >= 1.0 else replace(gains, alpha=gains.alpha * scale, k1=gains.k1 * scale,
                                                   k2=gains.k2 * scale)

    def summary(self) -> dict[str, float | int | None]:
        h = np.array(self.horizons_ms) if self.horizons_ms else None
        return {"prediction_horizon_p50_ms": float(np.percentile(h, 50)) if h is not None else None,
                "prediction_horizon_p99_ms": float(np.percentile(h, 99)) if h is not None else None,
                "degraded_ticks": self.degraded_ticks}
