"""The vehicle's telemetry at one wake (`telemetry.Snapshot`), each field converted to its wire frame on first
use: most wakes send one or two streams (LOCAL_POSITION_NED, ATTITUDE_QUATERNION), which need four fields
of the thirty. Local NED about the spawn point, FRD body, optional sensor noise (drawn once per wake, `WakeNoise`)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Callable, Generic, TypeVar

import numpy as np

from gcs.control.frames import (
    enu_offset_to_geodetic,
    enu_to_ned,
    euler_enu_to_ned,
    euler_to_quat,
    flu_to_frd,
    quat_enu_flu_to_ned_frd,
)
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, Px4Mode

from .telemetry import MissionStatus

if TYPE_CHECKING:
    from gcs.control.quadrotor import QuadrotorParams, RigidBodyState
    from gcs.scenario.model import Home, NoiseSpec

    from .autopilot import InnerCommand
    from .state import FlightState

T = TypeVar("T")
NO_TARGET = np.full(3, np.nan)
NO_TARGET.flags.writeable = False


class lazy(Generic[T]):
    """A field computed on first use and kept in the instance: `functools.cached_property` without the lock it
    takes on every first use before Python 3.12 (a snapshot lives for one wake of one thread: it needs none)."""

    def __init__(self, fn: Callable[[Any], T]) -> None:
        self._fn, self._name = fn, fn.__name__
        self.__doc__ = fn.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name

    def __get__(self, obj: Any, owner: type | None = None) -> T:
        if obj is None:
            return self  # type: ignore[return-value]
        value = obj.__dict__[self._name] = self._fn(obj)  # later reads find it in __dict__, not here
        return value


class WakeNoise:
    """A vehicle's sensor noise, one draw per wake: the position, velocity and attitude offsets drawn together, in
    that order, by the first snapshot of the wake that reads any of them, and shared by every snapshot of the wake
    (a host sends the fixed-rate streams before the vehicle's other traffic: `telemetry_batch`)."""

    def __init__(self, spec: "NoiseSpec", rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        self._drawn: tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None] | None = None

    def new_wake(self) -> None:
        self._drawn = None

    def offsets(self) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """(position m, velocity m/s, attitude rad) offsets of this wake; None where that noise is off."""
        if self._drawn is None:
            s, r = self.spec, self.rng
            self._drawn = (r.normal(0.0, s.position_m, 3) if s.position_m > 0 else None,
                           r.normal(0.0, s.velocity_mps, 3) if s.velocity_mps > 0 else None,
                           r.normal(0.0, s.attitude_rad, 3) if s.attitude_rad > 0 else None)
        return self._drawn


@dataclass(frozen=True, kw_only=True)
class BodyView:
    """What telemetry reads of a vehicle at one wake: its true body and what acts on it, its modes, where it
    is, its sensor noise and the health of its links."""

    body: "RigidBodyState"
    contact: bool
    command: "InnerCommand"
    model: "QuadrotorParams"
    fsm: "FlightState"
    noise: WakeNoise
    home: "Home"
    spawn: np.ndarray
    wall0: float
    elapsed_s: float
    load_permille: int
    link_errors: Callable[[], int]  # MAVLink frames refused, over every link
    uplink_loss: Callable[[], float]  # the main link's measured loss fraction


class VehicleSnapshot:
    """`telemetry.Snapshot` of a `BodyView`, each field computed on first use."""

    def __init__(self, view: BodyView) -> None:
        self._v = view
        self._elapsed = view.elapsed_s

    # --- the body, with sensor noise ---------------------------------------------------------
    @lazy
    def _p_enu(self) -> np.ndarray:
        dp = self._v.noise.offsets()[0]
        return self._v.body.p if dp is None else self._v.body.p + dp

    @lazy
    def _v_enu(self) -> np.ndarray:
        dv = self._v.noise.offsets()[1]
        return self._v.body.v if dv is None else self._v.body.v + dv

    @lazy
    def _eta_enu(self) -> np.ndarray:
        de = self._v.noise.offsets()[2]
        return self._v.body.eta if de is None else self._v.body.eta + de

    # what a batch of vehicles' telemetry reads (`telemetry_batch`): the same noisy values, drawn on first use
    def position_enu(self) -> np.ndarray:
        return self._p_enu

    def velocity_enu(self) -> np.ndarray:
        return self._v_enu

    def attitude_enu(self) -> np.ndarray:
        return self._eta_enu

    def rates_flu(self) -> np.ndarray:
        return self._v.body.omega

    @property
    def spawn_m(self) -> np.ndarray:
        return self._v.spawn

    @lazy
    def _geodetic(self) -> tuple[float, float, float]:
        h = self._v.home
        return enu_offset_to_geodetic(self._p_enu, h.lat_deg, h.lon_deg, h.alt_m)

    @property
    def _tracking(self) -> bool:
        fsm = self._v.fsm
        return fsm.armed and fsm.mode != Px4Mode.OFFBOARD and not fsm.ground_idle

    # --- time ------------------------------------------------------------------------------------
    @lazy
    def time_boot_ms(self) -> int:
        return int(self._elapsed * 1e3) & 0xFFFFFFFF

    @lazy
    def time_usec(self) -> int:
        return int(self._elapsed * 1e6)

    @lazy
    def time_unix_usec(self) -> int:
        return int((self._v.wall0 + self._elapsed) * 1e6)

    def _utc_us(self, t: float | None) -> int:
        """A time of the vehicle's clock (s) as UTC microseconds; 0 for none."""
        return 0 if t is None else int((self._v.wall0 + t - self._v.fsm.boot_s) * 1e6)

    @lazy
    def arming_time_utc_us(self) -> int:
        return self._utc_us(self._v.fsm.armed_at)

    @lazy
    def takeoff_time_utc_us(self) -> int:
        fsm = self._v.fsm
        return self._utc_us(fsm.takeoff_at if fsm.armed else None)

    @lazy
    def flight_number(self) -> int:
        return self._v.fsm.flights

    # --- state in wire frames ------------------------------------------------------------------
    @lazy
    def p_ned_m(self) -> np.ndarray:
        return enu_to_ned(self._p_enu - self._v.spawn)

    @lazy
    def height_m(self) -> float:
        return float(self._p_enu[2] - self._v.spawn[2])

    @lazy
    def v_ned_mps(self) -> np.ndarray:
        return enu_to_ned(self._v_enu)

    @lazy
    def q_ned_frd(self) -> np.ndarray:
        return quat_enu_flu_to_ned_frd(euler_to_quat(self._eta_enu))

    @lazy
    def euler_ned_rad(self) -> np.ndarray:
        return euler_enu_to_ned(self._eta_enu)

    @lazy
    def rates_frd_rad_s(self) -> np.ndarray:
        return flu_to_frd(self._v.body.omega)

    @lazy
    def lat_deg(self) -> float:
        return self._geodetic[0]

    @lazy
    def lon_deg(self) -> float:
        return self._geodetic[1]

    @lazy
    def alt_amsl_m(self) -> float:
        return self._geodetic[2]

    @lazy
    def specific_force_frd_mps2(self) -> np.ndarray:
        v = self._v
        f_up = v.model.gravity_mps2 if v.contact else v.command.thrust_n / v.model.mass_kg
        return np.array([0.0, 0.0, -f_up])  # along body z only: the sim has no drag model here

    # --- setpoints and targets -----------------------------------------------------------------
    @lazy
    def target_q_ned_frd(self) -> np.ndarray:
        return quat_enu_flu_to_ned_frd(euler_to_quat(self._v.command.eta_sp_rad))

    @lazy
    def target_euler_ned_rad(self) -> np.ndarray:
        return euler_enu_to_ned(self._v.command.eta_sp_rad)

    @lazy
    def target_thrust(self) -> float:
        return self._v.command.thrust_normalised(self._v.model)

    @lazy
    def target_type_mask(self) -> int:
        sp = self._v.fsm.setpoint  # an attitude setpoint's own mask; else what the vehicle holds: attitude, thrust
        return getattr(sp, "type_mask", ATTITUDE_THRUST_TYPE_MASK)

    @lazy
    def target_p_ned_m(self) -> np.ndarray:
        return enu_to_ned(self._v.fsm.mode_target_m - self._v.spawn) if self._tracking else NO_TARGET

    @lazy
    def target_v_ned_mps(self) -> np.ndarray:
        return enu_to_ned(self._v.fsm.mode_velocity_mps) if self._tracking else NO_TARGET

    # --- status ----------------------------------------------------------------------------------
    @property
    def base_mode(self) -> int:
        return self._v.fsm.base_mode

    @property
    def custom_mode(self) -> int:
        return self._v.fsm.custom_mode

    @property
    def system_status(self) -> int:
        return self._v.fsm.system_status

    @property
    def landed_state(self) -> int:
        return self._v.fsm.landed_state

    @lazy
    def errors_comm(self) -> int:
        return self._v.link_errors()

    @lazy
    def drop_rate_comm(self) -> int:
        return round(10_000 * self._v.uplink_loss())

    @property
    def load_permille(self) -> int:
        return self._v.load_permille

    @lazy
    def mission(self) -> MissionStatus:
        fsm = self._v.fsm
        return fsm.mission.status(fsm.mode == Px4Mode.MISSION) if fsm.mission is not None else MissionStatus()
