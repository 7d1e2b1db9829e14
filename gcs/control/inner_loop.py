"""The vehicle's inner loop as one pure step: command filter + attitude TSMC at the attitude rate,
rigid-body physics at the physics rate, with a zero-order hold on the setpoint between calls.

The law is `inner_step_c`, over components: plain floats for one vehicle (the simvehicle process) or
arrays for a batch (the offline simulator), see `numerics`. `inner_step` is its adapter for (..., 3) arrays.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .attitude import CommandFilterParams, attitude_torque_c, command_filter_step_c
from .numerics import V3, Num, as_num, split3, vec3
from .quadrotor import QuadrotorParams, RigidBodyComponents, RigidBodyState, euler_trig, step_c
from .tsmc import TsmcGains


@dataclass(frozen=True)
class InnerLoopParams:
    model: QuadrotorParams
    attitude_gains: TsmcGains
    command_filter: CommandFilterParams  # with max_accel_rad_s2 set (`from_rates` derives it from the model)
    physics_dt: float  # s
    attitude_every: int  # physics steps per attitude update (physics_hz / attitude_hz)

    def __post_init__(self) -> None:
        if not self.physics_dt > 0 or self.attitude_every < 1:
            raise ValueError("inner loop needs physics_dt > 0 and attitude_every >= 1")
        if self.command_filter.max_accel_rad_s2 is None:
            raise ValueError("inner loop needs command_filter.max_accel_rad_s2 set (use from_rates or for_model)")

    @property
    def attitude_dt(self) -> float:
        return self.physics_dt * self.attitude_every

    @classmethod
    def from_rates(
        cls,
        model: QuadrotorParams,
        attitude_gains: TsmcGains,
        command_filter: CommandFilterParams,
        physics_hz: float,
        attitude_hz: float,
    ) -> "InnerLoopParams":
        return cls(model, attitude_gains, command_filter.for_model(model), 1.0 / physics_hz,
                   max(1, round(physics_hz / attitude_hz)))


@dataclass(frozen=True)
class InnerLoopState:
    body: RigidBodyState
    eta_f: np.ndarray = field(default_factory=lambda: np.zeros(3))  # filtered eta_d
    eta_f_dot: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))  # held between attitude updates
    on_ground: np.ndarray = field(default_factory=lambda: np.array(True))
    tick: int = 0


class InnerLoopComponents(NamedTuple):
    """InnerLoopState by component: floats for one vehicle, arrays for a batch."""

    body: RigidBodyComponents
    eta_f: V3
    eta_f_dot: V3
    torque: V3
    on_ground: Num  # bool, or a bool array
    tick: int

    @classmethod
    def from_state(cls, s: InnerLoopState) -> "InnerLoopComponents":
        on_ground = np.asarray(s.on_ground)
        return cls(RigidBodyComponents.from_state(s.body), split3(s.eta_f), split3(s.eta_f_dot), split3(s.torque),
                   bool(on_ground) if on_ground.ndim == 0 else on_ground, s.tick)

    def to_state(self) -> InnerLoopState:
        return InnerLoopState(self.body.to_state(), vec3(*self.eta_f), vec3(*self.eta_f_dot), vec3(*self.torque),
                              np.asarray(self.on_ground), self.tick)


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


def inner_step_c(
    s: InnerLoopComponents,
    eta_sp: V3,
    thrust_n: Num,
    params: InnerLoopParams,
    wind_n: V3 | None = None,
) -> InnerLoopComponents:
    """One physics step; every `attitude_every` steps also the filter and attitude law (eqs. 20-23)."""
    eta_f, eta_f_dot, torque = s.eta_f, s.eta_f_dot, s.torque
    trig = euler_trig(s.body.eta)  # shared by the attitude law and the physics
    if s.tick % params.attitude_every == 0:
        eta_f, eta_f_dot, eta_f_ddot = command_filter_step_c(eta_f, eta_f_dot, eta_sp, params.command_filter,
                                                             params.attitude_dt)
        torque = attitude_torque_c(s.body.eta, s.body.omega, eta_f, eta_f_dot, eta_f_ddot, params.model,
                                   params.attitude_gains, trig)
    body, on_ground = step_c(s.body, thrust_n, torque, params.model, params.physics_dt, wind_n, trig)
    return InnerLoopComponents(body, eta_f, eta_f_dot, torque, on_ground, s.tick + 1)


# The float laws of this module, as `simvehicle.compiled` compiles them.
FLOAT_LAWS = (inner_step_c,)


def inner_step(
    s: InnerLoopState,
    eta_sp: np.ndarray,
    thrust_n: np.ndarray,
    params: InnerLoopParams,
    wind_n: np.ndarray | None = None,
) -> InnerLoopState:
    """`inner_step_c` on (..., 3) arrays (a single vehicle runs on floats, a batch on arrays)."""
    c = inner_step_c(InnerLoopComponents.from_state(s), split3(eta_sp), as_num(np.asarray(thrust_n, dtype=float)),
                     params, None if wind_n is None else split3(wind_n))
    return c.to_state()
