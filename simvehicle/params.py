"""One vehicle's parameter values (the table is `param_table`): PX4's wire encoding, validated sets, and the
`Behaviour` the values mean. Pure.

Wire encoding as PX4's `MavlinkParametersManager`: REAL32 values travel as floats; INT32 values travel
bytewise, the four bytes of the int32 copied into the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
advertised in AUTOPILOT_VERSION). pymavlink carries the field as a Python float, which sets the quiet bit of
signalling-NaN patterns, so ints whose bytes form one cannot travel unchanged and are refused.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass
from typing import Mapping

from gcs.mavlink.px4 import Px4Mode
from gcs.control.velocity_cascade import CascadeGains, CascadeLimits

from .param_table import BY_NAME, INDEX, INT32, PARAMS, ParamDef
from .navigator import ReturnParams
from .state import Behaviour

HASH_CHECK = "_HASH_CHECK"  # PX4's pseudo-parameter: the CRC32 of the whole list, for a GCS cache
OBL_ACTIONS = {4: Px4Mode.LAND, 5: Px4Mode.HOLD}  # COM_OBL_RC_ACT
DLL_ACTIONS: dict[int, Px4Mode | None] = {0: None, 1: Px4Mode.HOLD, 3: Px4Mode.LAND}  # NAV_DLL_ACT
DLL_EXCEPT_OFFBOARD = 1 << 2  # COM_DLL_EXCEPT bit 2
_F32 = struct.Struct("<f")
_I32 = struct.Struct("<i")


class ParamRefused(ValueError):
    """A PARAM_SET that is not applied; the message says why."""


def _f32(x: float) -> float:
    return _F32.unpack(_F32.pack(x))[0]


def _travels(i: int) -> bool:
    """Whether an int32 survives bytewise encoding through a Python float (not a signalling-NaN pattern)."""
    return _I32.unpack(_F32.pack(_F32.unpack(_I32.pack(i))[0]))[0] == i


def encode(d: ParamDef, value: float) -> float:
    """The PARAM_VALUE.param_value of a stored value."""
    return _F32.unpack(_I32.pack(int(value)))[0] if d.type == INT32 else float(value)


def decode(d: ParamDef, wire_value: float, wire_type: int) -> float:
    """A PARAM_SET value, checked against the table's type, finiteness and implemented choices. The range is
    metadata, as in PX4, which stores a value outside it: so does this vehicle, unless what the value means is
    impossible here (`behaviour_of` refuses it: a speed <= 0, an unbounded gain)."""
    if wire_type != d.type:
        want = "INT32" if d.type == INT32 else "REAL32"
        raise ParamRefused(f"{d.name} is {want}, got param_type {wire_type}")
    if d.type == INT32:
        value: float = _I32.unpack(_F32.pack(wire_value))[0]  # bytewise, as PX4 decodes it
    else:
        if not math.isfinite(wire_value):
            raise ParamRefused(f"{d.name} must be finite, got {wire_value}")
        value = _f32(wire_value)
    if d.choices and int(value) not in d.choices:
        raise ParamRefused(f"{d.name}={value:g}: this vehicle implements {list(d.choices)}")
    if d.type == INT32 and not _travels(int(value)):
        raise ParamRefused(f"{d.name}={value:g} cannot travel bytewise through a float")
    return value


RC_IN_MODE_NONE = 4
AIRFRAME_XY_VEL_P_ACC = 2.4  # PX4 default 1.8: with this vehicle's attitude loop a 5 m step overshoots 8 % at 1.8


def _never_if_not_positive(s: float) -> float:
    return s if s > 0 else math.inf


def behaviour_of(v: Mapping[str, float], land_detect_s: float) -> Behaviour:
    """What the values mean for the state machine, the autopilot, the mission and the link."""
    return Behaviour(
        offboard_loss_timeout_s=v["COM_OF_LOSS_T"],
        offboard_loss_action=OBL_ACTIONS[int(v["COM_OBL_RC_ACT"])],
        disarm_after_land_s=_never_if_not_positive(v["COM_DISARM_LAND"]),
        disarm_preflight_s=_never_if_not_positive(v["COM_DISARM_PRFLT"]),
        gcs_loss_timeout_s=float(v["COM_DL_LOSS_T"]),
        gcs_loss_action=DLL_ACTIONS[int(v["NAV_DLL_ACT"])],
        gcs_loss_spares_offboard=bool(int(v["COM_DLL_EXCEPT"]) & DLL_EXCEPT_OFFBOARD),
        land_speed_mps=v["MPC_LAND_SPEED"],
        takeoff_alt_m=v["MIS_TAKEOFF_ALT"],
        takeoff_speed_mps=v["MPC_TKO_SPEED"],
        armable=bool(v["COM_ARMABLE"]),
        accept_setpoints=bool(v["MAV_FWDEXTSP"]),
        cruise_speed_mps=v["MPC_XY_CRUISE"],
        climb_speed_mps=v["MPC_Z_V_AUTO_UP"],
        descent_speed_mps=v["MPC_Z_V_AUTO_DN"],
        acceptance_radius_m=v["NAV_ACC_RAD"],
        altitude_radius_m=v["NAV_MC_ALT_RAD"],
        mission_retry_s=v["MAV_MIS_RETRY_T"],
        land_detect_s=land_detect_s,
        cascade_gains=CascadeGains(
            xy_pos_p=v["MPC_XY_P"], z_pos_p=v["MPC_Z_P"], xy_vel_p=v["MPC_XY_VEL_P_ACC"], z_vel_p=v["MPC_Z_VEL_P_ACC"],
            xy_vel_i=v["MPC_XY_VEL_I_ACC"], z_vel_i=v["MPC_Z_VEL_I_ACC"], xy_vel_d=v["MPC_XY_VEL_D_ACC"],
            z_vel_d=v["MPC_Z_VEL_D_ACC"]),
        cascade_limits=CascadeLimits(
            xy_vel_max_mps=v["MPC_XY_VEL_MAX"], z_vel_up_mps=v["MPC_Z_VEL_MAX_UP"], z_vel_down_mps=v["MPC_Z_VEL_MAX_DN"],
            xy_acc_max_mps2=v["MPC_ACC_HOR_MAX"]),
        brake_mps2=v["MPC_ACC_HOR"],
        fence_action=int(v["GF_ACTION"]),
        fence_max_horizontal_m=v["GF_MAX_HOR_DIST"],
        fence_max_vertical_m=v["GF_MAX_VER_DIST"],
        return_params=ReturnParams(
            return_alt_m=v["RTL_RETURN_ALT"], descend_alt_m=v["RTL_DESCEND_ALT"], land_delay_s=v["RTL_LAND_DELAY"],
            cone_half_angle_deg=float(v["RTL_CONE_ANG"])),
    )


@dataclass(frozen=True)
class BootValues:
    """What this vehicle is and what its scenario configures, as parameter values (the rest: PX4 defaults)."""

    system_id: int
    hover_thrust: float
    max_tilt_deg: float
    max_rate_deg_s: tuple[float, float, float]
    behaviour: Behaviour

    def values(self) -> dict[str, float]:
        b = self.behaviour
        action = {m: k for k, m in OBL_ACTIONS.items()}[b.offboard_loss_action]
        roll, pitch, yaw = self.max_rate_deg_s
        return {
            "MAV_SYS_ID": self.system_id, "MPC_THR_HOVER": self.hover_thrust, "MPC_TILTMAX_AIR": self.max_tilt_deg,
            "MC_ROLLRATE_MAX": roll, "MC_PITCHRATE_MAX": pitch, "MC_YAWRATE_MAX": yaw,
            "COM_OF_LOSS_T": b.offboard_loss_timeout_s, "COM_OBL_RC_ACT": action,
            "COM_DISARM_LAND": b.disarm_after_land_s if math.isfinite(b.disarm_after_land_s) else -1.0,
            "COM_DISARM_PRFLT": b.disarm_preflight_s if math.isfinite(b.disarm_preflight_s) else -1.0,
            # COM_DL_LOSS_T is a whole number of seconds in PX4
            "COM_DL_LOSS_T": max(1, round(b.gcs_loss_timeout_s)), "MPC_LAND_SPEED": b.land_speed_mps,
            # no RC in the simulation: booted as a PX4 flown without one is set up (4: no manual control)
            "COM_RC_IN_MODE": RC_IN_MODE_NONE,
            # the airframe's tuning of PX4's cascade for this vehicle's attitude loop (test_offboard_setpoints.py)
            "MPC_XY_VEL_P_ACC": AIRFRAME_XY_VEL_P_ACC,
        }


class ParamStore:
    """The values of one vehicle, shared by all its MAVLink links. `behaviour` follows every accepted set."""

    def __init__(self, boot: BootValues) -> None:
        self.values: dict[str, float] = {d.name: d.default for d in PARAMS}
        for name, value in boot.values().items():
            d = BY_NAME[name]
            self.values[name] = int(value) if d.type == INT32 else _f32(value)
        self._land_detect_s = boot.behaviour.land_detect_s
        self.behaviour = behaviour_of(self.values, self._land_detect_s)

    @property
    def count(self) -> int:
        return len(PARAMS)

    @staticmethod
    def index(name: str) -> int:
        """param_index of a name, -1 if unknown."""
        return INDEX.get(name, -1)

    def wire(self, index: int) -> tuple[str, float, int]:
        """(param_id, param_value, param_type) of one parameter, as PARAM_VALUE carries it."""
        d = PARAMS[index]
        return d.name, encode(d, self.values[d.name]), d.type

    def set(self, name: str, wire_value: float, wire_type: int) -> float:
        """Apply a PARAM_SET; raises ParamRefused (unknown names included) and changes nothing then."""
        d = BY_NAME.get(name)
        if d is None:
            raise ParamRefused(f"unknown parameter {name!r}")
        value = decode(d, wire_value, wire_type)
        if d.use == "fact":
            raise ParamRefused(f"{name} is read-only here")
        trial = dict(self.values, **{name: value})
        try:
            behaviour = behaviour_of(trial, self._land_detect_s)
        except (ValueError, KeyError) as exc:
            raise ParamRefused(f"{name}={value:g}: {exc}") from exc
        self.values, self.behaviour = trial, behaviour
        return value

    def hash(self) -> int:
        """_HASH_CHECK: CRC32 over every name and its value bytes (PX4 hashes its used parameters likewise)."""
        crc = 0
        for d in PARAMS:
            crc = zlib.crc32(d.name.encode() + _F32.pack(encode(d, self.values[d.name])), crc)
        return crc

    def hash_wire(self) -> float:
        """The hash as PX4 sends it: the uint32 copied into the float field (param_type UINT32)."""
        return _F32.unpack(struct.pack("<I", self.hash()))[0]

    def typed(self) -> list[tuple[str, float, int, float]]:
        """(name, value, type, PX4 default) in index order: the content of @PARAM/param.pck."""
        return [(d.name, self.values[d.name], d.type, d.default) for d in PARAMS]
