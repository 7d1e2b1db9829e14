"""The vehicle's inner loop as one pure step: command filter + attitude TSMC at the attitude rate,
rigid-body physics at the physics rate, with a zero-order hold on the setpoint between calls.

The simvehicle process and the offline simulator both call `inner_step`; arrays may be batched.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .attitude import CommandFilterParams, attitude_torque, command_filter_step
from .quadrotor import QuadrotorParams, RigidBodyState, step
from .tsmc import TsmcGains


@dataclass(frozen=True)
class InnerLoopParams:
    model: QuadrotorParams
    attitude_gains: TsmcGains
    command_filter: CommandFilterParams
    physics_dt: float  # s
    attitude_every: int  # physics steps per attitude update (physics_hz / attitude_hz)

    def __post_init__(self) -> None:
        if not self.physics_dt > 0 or self.attitude_every < 1:
            raise ValueError("inner loop needs physics_dt > 0 and attitude_every >= 1")

    @classmethod
    def from_rates(
        cls,
        model: QuadrotorParams,
        attitude_gains: TsmcGains,
        command_filter: CommandFilterParams,
        physics_hz: float,
        attitude_hz: float,
    ) -> "InnerLoopParams":
        return cls(model, attitude_gains, command_filter, 1.0 / physics_hz, max(1, round(physics_hz / attitude_hz)))


@dataclass(frozen=True)
class InnerLoopState:
    body: RigidBodyState
    eta_f: np.ndarray = field(default_factory=lambda: np.zeros(3))  # filtered eta_d
    eta_f_dot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))  # held between attitude updates
    on_ground: np.ndarray = field(default_factory=lambda: np.array(True))
    tick: int = 0


def initial_state(p: np.ndarray, yaw_rad: np.ndarray | float = 0.0) -> InnerLoopState:
    p = np.asarray(p, dtype=float)
    eta = np.zeros_like(p)
    eta[..., 2] = yaw_rad
    body = RigidBodyState(p=p.copy(), v=np.zeros_like(p), eta=eta, omega=np.zeros_like(p))
    return InnerLoopState(
        body=body,
        eta_f=eta.copy(),
        eta_f_dot=np.zeros_like(p),
        torque=np.zeros_like(p),
        on_ground=np.asarray(p[..., 2] <= 0.0),
    )


def inner_step(
    s: InnerLoopState,
    eta_sp: np.ndarray,
    thrust_n: np.ndarray,
    params: InnerLoopParams,
    wind_n: np.ndarray | None = None,
) -> InnerLoopState:
    """One physics step; every `attitude_every` steps also the filter and attitude law (eqs. 20-23)."""
    eta_f, eta_f_dot, torque = s.eta_f, s.eta_f_dot, s.torque
    if s.tick % params.attitude_every == 0:
        dt_att = params.physics_dt * params.attitude_every
        eta_f, eta_f_dot, eta_f_ddot = command_filter_step(eta_f, eta_f_dot, eta_sp, params.command_filter, dt_att)
        torque = attitude_torque(
            s.body.eta, s.body.omega, eta_f, eta_f_dot, eta_f_ddot, params.model, params.attitude_gains
        )
    body, on_ground = step(s.body, np.asarray(thrust_n, dtype=float), torque, params.model, params.physics_dt, wind_n)
    return replace(s, body=body, eta_f=eta_f, eta_f_dot=eta_f_dot, torque=torque, on_ground=on_ground, tick=s.tick + 1)
