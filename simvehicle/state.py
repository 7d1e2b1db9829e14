"""PX4-like mode, arming and failsafe logic (docs/px4-mavlink.md §1.3, §3.3-3.5), pure.

No sockets and no clock reads: every method takes `now` (s, any monotonic origin) so tests can
drive it step by step. The vehicle loop feeds it ground contact and position, and applies what it
decides; the MAVLink server maps its answers to COMMAND_ACK results.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gcs.control.velocity_cascade import CascadeGains, CascadeLimits
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.scenario.model import VehicleSpec

from .geofence import FENCE_ACTIONS, FenceWatch
from .guidance import Guidance, Speeds
from .mission_flight import MissionRunner
from .navigator import Brake, GoTo, Orbit, ReturnToLaunch, ReturnParams
from .setpoints import OffboardSetpoint

SUPPORTED_MODES = (Px4Mode.OFFBOARD, Px4Mode.HOLD, Px4Mode.LAND, Px4Mode.TAKEOFF, Px4Mode.MISSION, Px4Mode.RTL)
# modes PX4 does not arm in (its Land mode "prevents arming"); a disarm in one of them leaves the vehicle in HOLD, as
# PX4's user mode intention does on disarm, so that it can be armed again at once
NO_ARMING_MODES = (Px4Mode.LAND, Px4Mode.RTL, Px4Mode.ORBIT)
BRAKE_FROM_MPS = 0.5  # entering HOLD faster than this, the reference brakes to the stopping point (PX4's Loiter)



@dataclass(frozen=True)
class Behaviour:
    """What the vehicle's PX4 parameters mean (names in comments; `params.behaviour_of` maps them)."""

    offboard_loss_timeout_s: float = 1.0  # COM_OF_LOSS_T
    offboard_loss_action: Px4Mode = Px4Mode.HOLD  # COM_OBL_RC_ACT: 5 Hold, 4 Land
    disarm_after_land_s: float = 2.0  # COM_DISARM_LAND (inf: never)
    disarm_preflight_s: float = 10.0  # COM_DISARM_PRFLT (inf: never)
    gcs_loss_timeout_s: float = 10.0  # COM_DL_LOSS_T
    gcs_loss_action: Px4Mode | None = None  # NAV_DLL_ACT: 0 none, 1 Hold, 3 Land
    gcs_loss_spares_offboard: bool = False  # COM_DLL_EXCEPT bit 2
    land_speed_mps: float = 0.7  # MPC_LAND_SPEED
    takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT
    takeoff_speed_mps: float = 1.5  # MPC_TKO_SPEED
    armable: bool = True  # COM_ARMABLE
    accept_setpoints: bool = True  # MAV_FWDEXTSP
    cruise_speed_mps: float = 5.0  # MPC_XY_CRUISE (missions)
    climb_speed_mps: float = 3.0  # MPC_Z_V_AUTO_UP
    descent_speed_mps: float = 1.5  # MPC_Z_V_AUTO_DN
    acceptance_radius_m: float = 10.0  # NAV_ACC_RAD
    altitude_radius_m: float = 0.8  # NAV_MC_ALT_RAD
    mission_retry_s: float = 0.25  # MAV_MIS_RETRY_T
    land_detect_s: float = 0.3  # continuous ground contact before "landed"
    cascade_gains: CascadeGains = CascadeGains()  # MPC_XY_P .. MPC_Z_VEL_D_ACC: offboard trajectory setpoints
    cascade_limits: CascadeLimits = CascadeLimits()  # MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN, MPC_ACC_HOR_MAX
    brake_mps2: float = 3.0  # MPC_ACC_HOR: how hard HOLD brakes when entered while moving
    fence_action: int = 2  # GF_ACTION: 0 none, 1 warning, 2 Hold, 3 Return, 5 Land
    fence_max_horizontal_m: float = 0.0  # GF_MAX_HOR_DIST (0: off)
    fence_max_vertical_m: float = 0.0  # GF_MAX_VER_DIST (0: off)
    return_params: ReturnParams = ReturnParams(return_alt_m=60.0, descend_alt_m=30.0, land_delay_s=0.0,
                                               cone_half_angle_deg=45.0)  # RTL_RETURN_ALT, _DESCEND_ALT, ...

    def __post_init__(self) -> None:
        for name in ("offboard_loss_timeout_s", "disarm_preflight_s", "gcs_loss_timeout_s", "land_speed_mps",
                     "takeoff_alt_m", "takeoff_speed_mps", "cruise_speed_mps", "climb_speed_mps",
                     "descent_speed_mps", "acceptance_radius_m", "altitude_radius_m", "mission_retry_s", "brake_mps2"):
            value = getattr(self, name)
            if not (value > 0 and not math.isnan(value)):
                raise ValueError(f"{name} must be > 0, got {value}")
        if not (self.disarm_after_land_s >= 0 and self.land_detect_s >= 0):
            raise ValueError("disarm_after_land_s and land_detect_s must be >= 0")
        if self.offboard_loss_action not in (Px4Mode.HOLD, Px4Mode.LAND):
            raise ValueError(f"offboard_loss_action must be HOLD or LAND, got {self.offboard_loss_action}")
        if self.gcs_loss_action not in (None, Px4Mode.HOLD, Px4Mode.LAND):
            raise ValueError(f"gcs_loss_action must be None, HOLD or LAND, got {self.gcs_loss_action}")

    @classmethod
    def from_spec(cls, spec: VehicleSpec) -> "Behaviour":
        return cls(
            offboard_loss_timeout_s=spec.offboard_loss_timeout_s,
            offboard_loss_action=Px4Mode.LAND if spec.offboard_loss_action == "land" else Px4Mode.HOLD,
            disarm_after_land_s=spec.disarm_after_land_s,
            disarm_preflight_s=spec.disarm_preflight_s,
            gcs_loss_timeout_s=spec.gcs_loss_timeout_s,
            land_speed_mps=spec.land_speed_mps,
        )


@dataclass
class FlightState:
    """Arming, mode, landed detection and failsafes of one vehicle. Mutable; never reads a clock."""

    behaviour: Behaviour
    boot_s: float
    armed: bool = False
    mode: Px4Mode = Px4Mode.HOLD
    failsafe: bool = False
    landed: bool = True
    took_off: bool = False
    setpoint: OffboardSetpoint | None = None
    mode_target_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # ENU, where HOLD/LAND/TAKEOFF aim
    mode_velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))  # ENU, the target's velocity
    mode_yaw_rad: float = 0.0
    mode_entered_landed: bool = True
    gcs_lost: bool = False
    outbox: list[tuple[int, str]] = field(default_factory=list)  # (MAV_SEVERITY, text) for STATUSTEXT
    mission: MissionRunner | None = None  # MISSION mode flies it (the vehicle's stored mission)
    home_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # ENU, where Return goes (its boot position)
    rtl_flight: ReturnToLaunch | None = None  # the Return being flown (RTL mode)
    goto: GoTo | None = None  # a HOLD that flies somewhere (DO_REPOSITION)
    orbit: Orbit | None = None  # ORBIT mode flies it (DO_ORBIT)
    speed_override_mps: float | None = None  # DO_CHANGE_SPEED: the cruise speed until reset
    fence: FenceWatch = field(default_factory=FenceWatch)  # the geofence (uploaded zones, GF_MAX_*), GF_ACTION
    _p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _yaw: float = 0.0
    _v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _contact_since: float | None = None
    _landed_at: float = 0.0
    _armed_at: float = 0.0
    takeoff_at: float | None = None  # when it last left the ground armed (FLIGHT_INFORMATION)
    flights: int = 0  # arming count since boot (FLIGHT_INFORMATION.flight_uuid)
    _gcs_seen_at: float | None = None

    def __post_init__(self) -> None:
        self._contact_since = self.boot_s - self.behaviour.land_detect_s
        self._landed_at = self.boot_s

    @property
    def armed_at(self) -> float | None:
        return self._armed_at if self.armed else None

    @property
    def position(self) -> np.ndarray:
        """ENU, m, as of the last `update`."""
        return self._p.copy()

    def offboard_fresh(self, now: float) -> bool:
        sp = self.setpoint
        return sp is not None and now - sp.time_s <= self.behaviour.offboard_loss_timeout_s

    def on_setpoint(self, sp: OffboardSetpoint) -> None:
        """Proof of life in any mode; applied only in OFFBOARD (§3.5.1)."""
        self.setpoint = sp

    def on_gcs_heartbeat(self, now: float) -> None:
        if self.gcs_lost:
            self._say(mavlink2.MAV_SEVERITY_INFO, "GCS connection regained")
        self.gcs_lost = False
        self._gcs_seen_at = now

    def request_arm(self, now: float, arm: bool, force: bool = False) -> int:
        """COMPONENT_ARM_DISARM (§3.4, §3.5.4) -> MAV_RESULT."""
        if arm:
            if self.armed:
                return mavlink2.MAV_RESULT_ACCEPTED
            if not force and not self.behaviour.armable:
                self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Arming denied: COM_ARMABLE is 0")
                return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
            if not force and self.mode == Px4Mode.OFFBOARD and not self.offboard_fresh(now):
                self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Arming denied: no offboard signal")
                return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
            if not force and not self.landed:
                return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
            if not force and self.mode in NO_ARMING_MODES:
                self._say(mavlink2.MAV_SEVERITY_CRITICAL, f"Arming denied: {self.mode.name.capitalize()} mode")
                return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
            self.armed, self.took_off, self.failsafe, self._armed_at = True, False, False, now
            self.takeoff_at, self.flights = None, self.flights + 1
            self._enter(self.mode)
            self._say(mavlink2.MAV_SEVERITY_INFO, "Armed by external command")
            return mavlink2.MAV_RESULT_ACCEPTED
        if not self.armed:
            return mavlink2.MAV_RESULT_ACCEPTED
        if not force and not self.landed:
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        self._disarm("Disarmed by external command")
        return mavlink2.MAV_RESULT_ACCEPTED

    def request_mode(self, now: float, mode: Px4Mode | None) -> int:
        """DO_SET_MODE (§3.4, §3.5.3) -> MAV_RESULT. Disarmed, every supported mode is accepted."""
        if mode not in SUPPORTED_MODES:
            return mavlink2.MAV_RESULT_DENIED
        if mode == Px4Mode.MISSION and (self.mission is None or not self.mission.ready):
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Mission rejected: no valid mission")
            return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        if self.armed and mode == Px4Mode.OFFBOARD and not self.offboard_fresh(now):
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Switching to Offboard is currently not available")
            return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        if mode != self.mode or self.failsafe:
            self._enter(mode)
        self.failsafe = False
        return mavlink2.MAV_RESULT_ACCEPTED

    def request_goto(self, now: float, goto: GoTo, change_mode: bool) -> int:
        """DO_REPOSITION: a HOLD (PX4's Loiter) that flies to the point; only in HOLD unless `change_mode`, only
        armed (from the air, or armed on the ground: it takes off toward the point)."""
        if change_mode and (self.mode != Px4Mode.HOLD or self.failsafe):
            self.request_mode(now, Px4Mode.HOLD)
        if self.mode == Px4Mode.HOLD and self.armed:
            goto.start(self._p)
            self.goto, self.mode_entered_landed = goto, False
        return mavlink2.MAV_RESULT_ACCEPTED

    def request_orbit(self, now: float, orbit: Orbit) -> int:
        """DO_ORBIT: the ORBIT mode around the circle, armed and in the air."""
        if not self.armed or self.landed:
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, "Orbit: not available on the ground")
            return mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
        self.orbit, self.failsafe = orbit, False
        self._enter(Px4Mode.ORBIT)
        return mavlink2.MAV_RESULT_ACCEPTED

    def update(self, now: float, contact: bool, p_enu_m: np.ndarray, yaw_rad: float,
               v_enu_mps: np.ndarray | None = None) -> None:
        """Landed detection, offboard loss, takeoff completion, touchdown and auto-disarm, GCS loss."""
        self._p, self._yaw = np.array(p_enu_m, dtype=float), float(yaw_rad)
        if v_enu_mps is not None:
            self._v = v_enu_mps
        b = self.behaviour
        if contact:
            if self._contact_since is None:
                self._contact_since = now
            landed = now - self._contact_since >= b.land_detect_s
        else:
            self._contact_since, landed = None, False
        if landed and not self.landed:
            self._landed_at = now
        elif self.landed and not landed and self.armed:
            self.took_off, self.takeoff_at = True, now
        self.landed = landed
        if self._gcs_seen_at is not None and not self.gcs_lost and now - self._gcs_seen_at > b.gcs_loss_timeout_s:
            self.gcs_lost = True
            self._say(mavlink2.MAV_SEVERITY_WARNING, "GCS connection lost")
            spared = b.gcs_loss_spares_offboard and self.mode == Px4Mode.OFFBOARD
            if b.gcs_loss_action is not None and self.armed and not self.landed and not spared:
                self._enter(b.gcs_loss_action)  # NAV_DLL_ACT
                self.failsafe = True
                self._say(mavlink2.MAV_SEVERITY_CRITICAL, f"GCS connection lost, failsafe: {b.gcs_loss_action.name}")
        if not self.armed:
            return
        if b.fence_action and not self.landed and self.mission is not None and (
                self.mission.store.fence or b.fence_max_horizontal_m > 0 or b.fence_max_vertical_m > 0):
            self._check_fence()
        if self.mode == Px4Mode.OFFBOARD and not self.offboard_fresh(now):
            self._enter(b.offboard_loss_action)
            self.failsafe = True
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, f"Offboard loss, failsafe: {b.offboard_loss_action.name}")
        elif self.mode == Px4Mode.TAKEOFF and self._p[2] >= self.mode_target_m[2] - 0.1:
            self._enter(Px4Mode.HOLD)
        elif self.mode == Px4Mode.MISSION and self.mission is not None:
            s = self.speeds
            self._follow(self.mission.guide(now, self._p, s, takeoff_mps=b.takeoff_speed_mps,
                                            default_radius_m=b.acceptance_radius_m, alt_radius_m=b.altitude_radius_m))
            if self.mission.wants_return:  # a NAV_RETURN_TO_LAUNCH item: PX4 switches to Return
                self.mission.wants_return = False
                self._enter(Px4Mode.RTL)
        elif self.mode == Px4Mode.RTL and self.rtl_flight is not None:
            self._follow(self.rtl_flight.guide(now, self._p, self.speeds))
        elif self.mode == Px4Mode.HOLD and self.goto is not None:
            self._follow(self.goto.guide(now, self.speeds))
        elif self.mode == Px4Mode.ORBIT and self.orbit is not None:
            self._follow(self.orbit.guide(now, self.speeds))
        if self.landing and self.landed and (self.took_off or now - self._armed_at > b.land_detect_s):
            if self.mode == Px4Mode.MISSION and self.mission is not None:
                self.mission.touched_down()
            self._disarm("Landing detected, disarmed")
        elif self.landed and self.took_off and now - max(self._landed_at, self._armed_at) >= b.disarm_after_land_s:
            self._disarm("Disarmed after landing")
        elif self.landed and not self.took_off and now - self._armed_at >= b.disarm_preflight_s:
            self._disarm("Disarmed: no takeoff after arming")

    def _return_destination(self) -> np.ndarray:
        """PX4's RTL_TYPE 0: the closest safe point, home or one of the vehicle's rally points (landed on at home's
        ground height)."""
        best = self.home_m
        if self.mission is not None:
            for item in self.mission.store.rally:
                if item.x == 0 and item.y == 0:
                    continue  # no position: not a safe point
                q = self.mission.geo.point(item, self._p)
                q[2] = self.home_m[2]
                if np.hypot(*(q - self._p)[:2]) < np.hypot(*(best - self._p)[:2]):
                    best = q
        return best

    def _check_fence(self) -> None:
        b, store = self.behaviour, self.mission.store
        # PX4's GF_PREDICT: the point the vehicle would stop at, braking now, so that HOLD stops it inside
        h_speed = math.hypot(self._v[0], self._v[1])
        ahead = self._p + np.array([self._v[0], self._v[1], 0.0]) * (h_speed / (2.0 * b.brake_mps2))
        why = self.fence.check(ahead, items=store.fence, version=store.fence_version, geo=self.mission.geo,
                               home_m=self.home_m, max_horizontal_m=b.fence_max_horizontal_m,
                               max_vertical_m=b.fence_max_vertical_m)
        if why is None:
            return
        action = FENCE_ACTIONS.get(b.fence_action)
        self._say(mavlink2.MAV_SEVERITY_CRITICAL, f"Geofence violated: {why}")
        if action is not None and self.mode != action:
            self._enter(action)
            self.failsafe = True
            self._say(mavlink2.MAV_SEVERITY_CRITICAL, f"Geofence failsafe: {action.name}")

    def _follow(self, g: Guidance) -> None:
        self.mode_target_m, self.mode_velocity_mps = g.p_ref, g.v_ref
        if g.yaw_rad is not None:
            self.mode_yaw_rad = g.yaw_rad

    @property
    def speeds(self) -> Speeds:
        b = self.behaviour
        cruise = b.cruise_speed_mps if self.speed_override_mps is None else self.speed_override_mps
        return Speeds(cruise_mps=cruise, climb_mps=b.climb_speed_mps, descent_mps=b.descent_speed_mps)

    @property
    def landing(self) -> bool:
        """Descending to land: LAND, the last phase of a Return, a mission's NAV_LAND."""
        if self.mode == Px4Mode.RTL:
            return self.rtl_flight is not None and self.rtl_flight.landing
        if self.mode == Px4Mode.MISSION:
            return self.mission is not None and self.mission.landing
        return self.mode == Px4Mode.LAND

    @property
    def ground_idle(self) -> bool:
        """Armed on the ground in HOLD, LAND or RTL entered there: motors idle, like PX4 (no takeoff)."""
        return self.mode in (Px4Mode.HOLD, Px4Mode.LAND, Px4Mode.RTL) and self.mode_entered_landed and self.landed

    @property
    def base_mode(self) -> int:
        """§1.1: CUSTOM_MODE_ENABLED, SAFETY_ARMED, and the flags PX4 adds per mode."""
        bits = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.mode == Px4Mode.ORBIT:
            bits |= mavlink2.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        elif self.mode != Px4Mode.OFFBOARD:
            bits |= mavlink2.MAV_MODE_FLAG_AUTO_ENABLED | mavlink2.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            bits |= mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return bits

    @property
    def custom_mode(self) -> int:
        return self.mode.custom_mode

    @property
    def system_status(self) -> int:
        """§1.3: STANDBY disarmed, ACTIVE armed, CRITICAL armed with a failsafe active."""
        if not self.armed:
            return mavlink2.MAV_STATE_STANDBY
        return mavlink2.MAV_STATE_CRITICAL if self.failsafe else mavlink2.MAV_STATE_ACTIVE

    @property
    def landed_state(self) -> int:
        if self.landed:
            return mavlink2.MAV_LANDED_STATE_ON_GROUND
        if self.armed and self.landing:
            return mavlink2.MAV_LANDED_STATE_LANDING
        if self.armed and self.mode == Px4Mode.TAKEOFF:
            return mavlink2.MAV_LANDED_STATE_TAKEOFF
        return mavlink2.MAV_LANDED_STATE_IN_AIR

    def _enter(self, mode: Px4Mode) -> None:
        self.mode = mode
        self.mode_target_m = self._p.copy()
        if mode == Px4Mode.TAKEOFF:
            self.mode_target_m[2] += self.behaviour.takeoff_alt_m
        self.mode_velocity_mps = np.zeros(3)
        self.mode_yaw_rad = self._yaw
        self.mode_entered_landed = self.landed
        self.goto = None
        if mode == Px4Mode.HOLD and self.armed and not self.landed and math.hypot(self._v[0], self._v[1]) > BRAKE_FROM_MPS:
            self.goto = Brake(velocity_mps=np.array(self._v, dtype=float), decel_mps2=self.behaviour.brake_mps2)
            self.goto.start(self._p)
        if mode == Px4Mode.MISSION and self.mission is not None and self.armed:
            self.mission.start(self._p, self.landed, self.behaviour.takeoff_alt_m)
        self.rtl_flight = None
        if mode == Px4Mode.RTL and self.armed and not self.landed:
            self.rtl_flight = ReturnToLaunch(home=self._return_destination(), params=self.behaviour.return_params)
            self.rtl_flight.start(self._p)
        if mode == Px4Mode.ORBIT and self.orbit is not None:
            self.orbit.start(self._p, self._yaw)

    def _disarm(self, why: str) -> None:
        self.armed, self.failsafe = False, False
        self._say(mavlink2.MAV_SEVERITY_INFO, why)
        if self.mode in NO_ARMING_MODES:
            self._enter(Px4Mode.HOLD)

    def _say(self, severity: int, text: str) -> None:
        self.outbox.append((severity, text))
