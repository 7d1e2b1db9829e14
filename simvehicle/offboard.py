"""The outer loop of the offboard setpoints that are not an attitude (`setpoints.TrajectoryCommand`,
`setpoints.RateSetpoint`). A trajectory is flown by PX4's position cascade (`gcs.control.velocity_cascade`),
whose thrust vector goes through eq. 19 to the attitude TSMC; body rates move the attitude reference at those
rates (the inner loop tracks attitudes), held inside the tilt limit. Pure but for the tracker's own state.
"""
from __future__ import annotations

import math

import numpy as np

from gcs.control.frames import wrap_angle
from gcs.control.position import attitude_reference
from gcs.control.quadrotor import RigidBodyState, euler_rates
from gcs.control.velocity_cascade import CascadeState, cascade_force

from .autopilot import AutopilotParams, InnerCommand
from .setpoints import RateSetpoint, TrajectoryCommand
from .state import Behaviour

MAX_DT_S = 0.1  # a longer gap between two outer-loop steps integrates as this much


class OffboardTracker:
    """What the inner loop tracks for a trajectory or rate setpoint, stepped at the autopilot's rate. Keeps the
    cascade's state, the yaw held (the heading at the start, or integrated from a yaw rate) and the attitude
    reference a rate setpoint moves; starts afresh whenever the kind of setpoint changes."""

    def __init__(self) -> None:
        self.reset()

    def stop(self) -> None:
        """No trajectory or rate setpoint is flown now (cheap when none was)."""
        if self._kind is not None:
            self.reset()

    def reset(self) -> None:
        self._kind: type | None = None
        self._state = CascadeState()
        self._t: float | None = None
        self._yaw = 0.0
        self._eta_ref = np.zeros(3)

    def command(self, sp: TrajectoryCommand | RateSetpoint, body: RigidBodyState, now: float,
                params: AutopilotParams, behaviour: Behaviour) -> InnerCommand:
        if type(sp) is not self._kind:
            self.reset()
            self._kind, self._yaw, self._eta_ref = type(sp), float(body.eta[2]), np.array(body.eta, dtype=float)
        dt = 0.0 if self._t is None else min(max(now - self._t, 0.0), MAX_DT_S)
        self._t = now
        if isinstance(sp, RateSetpoint):
            rates = np.nan_to_num(sp.rates_flu_rps, nan=0.0)
            eta = self._eta_ref + euler_rates(self._eta_ref, rates) * dt
            tilt = params.limits.max_tilt_rad
            eta[:2] = np.clip(eta[:2], -tilt, tilt)
            eta[2] = wrap_angle(eta[2])
            self._eta_ref = eta
            return InnerCommand(eta.copy(), sp.thrust * params.model.max_thrust_n)
        ts = sp.setpoint
        if math.isfinite(ts.yaw_rad):
            self._yaw = ts.yaw_rad
        elif math.isfinite(ts.yaw_rate_rps):
            self._yaw = float(wrap_angle(self._yaw + ts.yaw_rate_rps * dt))
        u_p, self._state = cascade_force(p=body.p, v=body.v, setpoint=ts, state=self._state,
                                         gains=behaviour.cascade_gains, limits=behaviour.cascade_limits,
                                         model=params.model, thrust_limits=params.limits, dt=dt)
        u_t, eta_d = attitude_reference(u_p, np.float64(self._yaw))
        return InnerCommand(eta_d, float(u_t))
