"""What the inner loop tracks in each mode: the offboard setpoint, or the vehicle's own small position
controller for HOLD, LAND, TAKEOFF, MISSION, RTL and ORBIT (the project's position TSMC, eq. 15, through eq. 19); the
offboard trajectory and rate setpoints have their own outer loop (`offboard.OffboardTracker`). Pure."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.control.position import ThrustLimits, attitude_reference, limit_force, position_force
from gcs.control.quadrotor import QuadrotorParams, RigidBodyState
from gcs.control.tsmc import TsmcGains
from gcs.mavlink.px4 import Px4Mode

from .setpoints import AttitudeSetpoint
from .state import FlightState


@dataclass(frozen=True)
class AutopilotParams:
    model: QuadrotorParams
    hold_gains: TsmcGains
    limits: ThrustLimits


@dataclass(frozen=True)
class InnerCommand:
    """Held by the inner loop until the next command: eta_d (ENU/FLU ZYX, rad) and thrust (N)."""

    eta_sp_rad: np.ndarray
    thrust_n: float

    def thrust_normalised(self, model: QuadrotorParams) -> float:
        return self.thrust_n / model.max_thrust_n


def idle(yaw_rad: float) -> InnerCommand:
    """Level at the current heading, no thrust: disarmed or idling on the ground."""
    return InnerCommand(np.array([0.0, 0.0, yaw_rad]), 0.0)


def position_command(
    body: RigidBodyState, p_ref: np.ndarray, v_ref: np.ndarray, yaw_rad: float, params: AutopilotParams
) -> InnerCommand:
    """u_p from the position TSMC (eq. 15), limited, then thrust and eta_d by eq. 19."""
    u_p = limit_force(position_force(body.p, body.v, p_ref, v_ref, params.model, params.hold_gains),
                      params.model, params.limits)
    u_t, eta_d = attitude_reference(u_p, np.float64(yaw_rad))
    return InnerCommand(eta_d, float(u_t))


def mode_command(fsm: FlightState, body: RigidBodyState, params: AutopilotParams) -> InnerCommand:
    yaw = float(body.eta[2])
    if not fsm.armed or fsm.ground_idle:
        return idle(yaw)
    if fsm.mode == Px4Mode.OFFBOARD:
        sp = fsm.setpoint
        if not isinstance(sp, AttitudeSetpoint):  # none yet; trajectories and rates: `offboard.OffboardTracker`
            return idle(yaw)
        return InnerCommand(sp.eta_enu_rad, sp.thrust * params.model.max_thrust_n)
    target = fsm.mode_target_m
    if fsm.landing:  # LAND, or a Return's last phase
        # Hold xy, descend at MPC_LAND_SPEED: zero height error, velocity reference only.
        p_ref = np.array([target[0], target[1], body.p[2]])
        v_ref = np.array([0.0, 0.0, -fsm.behaviour.land_speed_mps])
        return position_command(body, p_ref, v_ref, fsm.mode_yaw_rad, params)
    return position_command(body, target, fsm.mode_velocity_mps, fsm.mode_yaw_rad, params)  # the other auto modes
