"""What a probe is and what it runs with: the registry (`@probe`, PROBES), the Fail a probe raises and the Result the
runner records, the geometry the probes share, and Ctx: the MAVSDK plugins, waiting, the vehicle's state, flying
(arm, take off) and the recovery to landed and disarmed between probes."""
from __future__ import annotations

import copy
import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

from mavsdk import Mavsdk, MavsdkError
from mavsdk.plugins.action import Action
from mavsdk.plugins.ftp import Ftp
from mavsdk.plugins.geofence import Geofence
from mavsdk.plugins.info import Info
from mavsdk.plugins.log_files import LogFiles
from mavsdk.plugins.mavlink_direct import MavlinkDirect
from mavsdk.plugins.mission import Mission
from mavsdk.plugins.mission_raw import MissionRaw
from mavsdk.plugins.offboard import Offboard
from mavsdk.plugins.param import Param
from mavsdk.plugins.telemetry import LandedState, Telemetry

if TYPE_CHECKING:  # the harness is importable once __main__ has put its folder on sys.path
    from simvehicle_harness import VehicleProcess

MAX_PROBE_S = 30.0
EARTH_R = 6378137.0


# --- geometry -------------------------------------------------------------------------------------------------
def offset(lat: float, lon: float, north: float, east: float) -> tuple[float, float]:
    return (lat + math.degrees(north / EARTH_R),
            lon + math.degrees(east / (EARTH_R * math.cos(math.radians(lat)))))


def dist_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    n = math.radians(lat2 - lat1) * EARTH_R
    e = math.radians(lon2 - lon1) * EARTH_R * math.cos(math.radians(lat1))
    return math.hypot(n, e)


def angle_diff_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


# --- probes ---------------------------------------------------------------------------------------------------
class Fail(Exception):
    """The vehicle did not do what PX4 does; the message says what it did."""


@dataclass
class Probe:
    name: str
    expect: str
    fn: Callable[["Ctx"], str | None]
    timeout: float


PROBES: list[Probe] = []


def probe(name: str, timeout: float = 10.0):
    def deco(fn):
        PROBES.append(Probe(name, " ".join((fn.__doc__ or "").split()), fn, min(timeout, MAX_PROBE_S)))
        return fn
    return deco


def err(e: BaseException) -> str:
    if isinstance(e, MavsdkError) and hasattr(e, "result"):
        return f"{getattr(e, 'origin', '?')} -> {e.result.name}"
    return f"{type(e).__name__}: {e}"


def name_of(x) -> str:
    return getattr(x, "name", str(x))


class Ctx:
    """The MAVSDK plugins, the vehicle, and the helpers a probe uses. `for_probe()` gives each probe its own cancel
    event, so that a probe that outlived its timeout stops at its next wait."""

    def __init__(self, sdk: Mavsdk, system, vp: VehicleProcess, tmp: Path) -> None:
        self.sdk, self.system, self.vp, self.tmp = sdk, system, vp, tmp
        self.tel, self.action, self.param, self.info = Telemetry(system), Action(system), Param(system), Info(system)
        self.offboard, self.mission, self.raw = Offboard(system), Mission(system), MissionRaw(system)
        self.geofence, self.logs, self.ftp = Geofence(system), LogFiles(system), Ftp(system)
        self.direct = MavlinkDirect(system)
        self.shared: dict = {"offboard_touched": False}
        self.cancel = threading.Event()
        self.home = None

    def for_probe(self) -> "Ctx":
        c = copy.copy(self)
        c.cancel = threading.Event()
        return c

    # waiting
    def sleep(self, s: float) -> None:
        if self.cancel.wait(s):
            raise Fail("cancelled: the probe's time was up")

    def wait(self, pred: Callable[[], object], timeout: float, what: str, period: float = 0.1):
        end = time.monotonic() + timeout
        while True:
            v = pred()
            if v:
                return v
            if time.monotonic() > end:
                raise Fail(f"no {what} within {timeout:g} s ({self.state()})")
            self.sleep(period)

    def check(self, cond: object, msg: str) -> None:
        if not cond:
            raise Fail(msg)

    # state
    def mode(self) -> str:
        return name_of(self.tel.flight_mode())

    def rel_alt(self) -> float:
        return self.tel.position().relative_altitude_m

    def yaw(self) -> float:
        return self.tel.attitude_euler().yaw_deg

    def ned(self):
        return self.tel.position_velocity_ned()

    def landed(self) -> bool:
        return self.tel.landed_state() == LandedState.ON_GROUND

    def state(self) -> str:
        try:
            p = self.tel.position()
            return (f"mode {self.mode()}, {'armed' if self.tel.armed() else 'disarmed'}, "
                    f"{name_of(self.tel.landed_state())}, alt {p.relative_altitude_m:.2f} m")
        except Exception as e:  # noqa: BLE001
            return f"state unavailable: {err(e)}"

    def from_home(self) -> float:
        p = self.tel.position()
        return dist_m(self.home.latitude_deg, self.home.longitude_deg, p.latitude_deg, p.longitude_deg)

    # flying
    def ensure_ground(self) -> None:
        self.wait(lambda: self.landed() and not self.tel.armed(), 8, "landed and disarmed vehicle to start from")

    def arm(self) -> None:
        self.ensure_ground()
        self.action.arm()
        self.wait(self.tel.armed, 3, "armed state")

    def takeoff(self) -> float:
        """Arm, take off to MIS_TAKEOFF_ALT and wait for HOLD there; the altitude it reached."""
        target = self.action.get_takeoff_altitude()
        self.arm()
        self.action.takeoff()
        self.wait(lambda: self.tel.in_air() and self.rel_alt() > target - 0.4 and self.mode() == "HOLD", 15,
                  f"hover at MIS_TAKEOFF_ALT {target:g} m in HOLD")
        self.sleep(0.5)
        return self.rel_alt()

    def touch_offboard(self) -> None:
        self.shared["offboard_touched"] = True

    def set_params(self, **values: float) -> None:
        for k, v in values.items():
            self.param.set_param_float(k, float(v))

    def count_messages(self, name: str, seconds: float) -> float:
        """The rate (Hz) of a MAVLink message from the vehicle, counted by MavlinkDirect over `seconds`."""
        n = [0]

        def cb(msg, _ud):
            if msg.system_id == 1:
                n[0] += 1
        h = self.direct.subscribe_message(name, cb)
        try:
            self.sleep(0.3)
            n[0] = 0
            self.sleep(seconds)
            return n[0] / seconds
        finally:
            self.direct.unsubscribe_message(h)

    # recovery between probes
    def recover(self) -> str:
        """Back to landed and disarmed; '' if nothing had to be done, else what was done (and what failed)."""
        notes: list[str] = []
        if self.shared.get("offboard_touched"):
            self.shared["offboard_touched"] = False
            try:
                self.offboard.stop()  # also stops MAVSDK's setpoint stream
            except Exception:  # noqa: BLE001
                pass
        try:
            if not self.landed() or self.rel_alt() > 0.3:
                notes.append("landed it")
                try:
                    self.action.land()
                except Exception as e:  # noqa: BLE001
                    notes.append(f"land() {err(e)}")
                # PX4 descends at MPC_LAND_SPEED (0.7 m/s): give a high vehicle the time it needs, within reason
                budget = min(60.0, 10.0 + max(0.0, self.rel_alt()) / 0.6)
                try:
                    self.wait(lambda: self.landed() and not self.tel.armed(), budget / 2, "landing and disarm")
                except Fail:
                    if self.mode() != "LAND":
                        notes.append(f"not in LAND ({self.mode()}): land() again")
                        self.action.land()
                    self.wait(lambda: self.landed() and not self.tel.armed(), budget / 2, "landing and disarm")
            if self.tel.armed():
                notes.append("disarmed it")
                for _ in range(3):
                    try:
                        self.action.disarm()
                        break
                    except Exception:  # noqa: BLE001
                        self.sleep(0.5)
                self.wait(lambda: not self.tel.armed(), 3, "disarm")
        except Exception as e:  # noqa: BLE001
            notes.append(f"recovery failed: {err(e)}")
        return ", ".join(notes)


def expect_refusal(fn: Callable, *args, ok: tuple = ()) -> MavsdkError:
    """Call a MAVSDK method that PX4 refuses; the error it raised (Fail if it succeeded)."""
    try:
        fn(*args)
    except MavsdkError as e:
        if ok and e.result not in ok:
            raise Fail(f"refused, but with {err(e)} (PX4: {'/'.join(r.name for r in ok)})") from e
        return e
    raise Fail(f"{getattr(fn, '__name__', fn)}() succeeded")


# --- what the runner records of a probe -----------------------------------------------------------------------
@dataclass
class Result:
    name: str
    ok: bool
    detail: str
    expect: str
    seconds: float
    vehicle_log: list[str] = field(default_factory=list)
    mavsdk_log: list[str] = field(default_factory=list)
