"""The PX4 parameters this vehicle exposes: one table, the single source of names, MAVLink types, units,
ranges and PX4 defaults. Pure data.

Sources: PX4/PX4-Autopilot `src/modules/commander/commander_params.yaml`, `src/modules/mavlink/mavlink_params.yaml`,
`src/modules/mc_pos_control/multicopter_*_params.c`, `src/modules/mc_att_control/mc_att_control_params.c`,
`src/modules/navigator/{mission,navigator,rtl,geofence}_params.c`, `src/lib/battery/module.yaml`,
`src/lib/systemlib/system_params.c`, and the names `MavlinkParametersManager::send()` always exposes because
QGroundControl "can't tolerate not finding" them (`src/modules/mavlink/mavlink_parameters.cpp`).

`use` says what a parameter does here:
  behaviour  a PARAM_SET changes what the vehicle does (`params.ParamStore.behaviour`)
  fact       read-only: describes this vehicle (identity, airframe, the gains it flies); a set is refused
  stored     kept and echoed like PX4 stores it; nothing in the simulation reads it
`min`/`max` are metadata, as in PX4: a value outside them is stored (and refused only where its meaning is
impossible here, `params.behaviour_of`). `choices`, when given, are the enum values this vehicle implements; others
are refused.
"""
from __future__ import annotations

from dataclasses import dataclass

from gcs.mavlink.px4 import mavlink2

INT32 = mavlink2.MAV_PARAM_TYPE_INT32
REAL32 = mavlink2.MAV_PARAM_TYPE_REAL32
INT32_RANGE = (-(2**31), 2**31 - 1)


@dataclass(frozen=True)
class ParamDef:
    name: str
    type: int  # INT32 or REAL32, as PX4 stores it
    default: float  # PX4's default (the value this vehicle boots with unless its scenario says otherwise)
    unit: str
    min: float
    max: float
    use: str  # behaviour | fact | stored
    choices: tuple[int, ...] = ()
    note: str = ""

    def __post_init__(self) -> None:
        if self.type not in (INT32, REAL32) or self.use not in ("behaviour", "fact", "stored"):
            raise ValueError(f"{self.name}: bad type or use")
        if len(self.name) > 16 or not self.min <= self.default <= self.max:
            raise ValueError(f"{self.name}: name longer than 16 or default outside [min, max]")


_I, _F = INT32, REAL32
_LO, _HI = INT32_RANGE
_BIG = 3.4e38  # no limit (a REAL32)

PARAMS: tuple[ParamDef, ...] = tuple(sorted((ParamDef(*row) for row in (
    # identity and MAVLink
    ("MAV_SYS_ID", _I, 1, "", 1, 250, "fact", (), "the agent id; PX4 needs a reboot to change it"),
    ("MAV_COMP_ID", _I, 1, "", 1, 250, "fact"),
    ("MAV_TYPE", _I, 2, "", 0, 23, "fact", (), "2 = quadrotor"),
    ("MAV_PROTO_VER", _I, 2, "", 1, 2, "fact", (), "MAVLink 2 only"),
    ("MAV_FWDEXTSP", _I, 1, "", 0, 1, "behaviour", (0, 1), "0: SET_ATTITUDE_TARGET is ignored"),
    ("MAV_HASH_CHK_EN", _I, 1, "", 0, 1, "behaviour", (0, 1), "1: _HASH_CHECK leads the parameter list"),
    ("MAV_MIS_RETRY_T", _F, 0.25, "s", 0.05, 5.0, "behaviour", (), "mission transfer re-request period"),
    ("SYS_AUTOSTART", _I, 10040, "", 0, 9999999, "fact", (), "PX4's SIH quadrotor airframe"),
    ("SYS_HITL", _I, 0, "", -1, 2, "fact"),
    ("SYS_PARAM_VER", _I, 1, "", 0, _HI, "stored"),
    ("CBRK_SUPPLY_CHK", _I, 894281, "", 0, 894281, "stored", (), "what PX4 SITL sets"),
    # commander: arming, failsafes, offboard
    ("COM_ARMABLE", _I, 1, "", 0, 1, "behaviour", (0, 1), "0: arming is refused"),
    ("COM_ARM_WO_GPS", _I, 1, "", 0, 2, "stored"),
    ("COM_OF_LOSS_T", _F, 1.0, "s", 0.01, 60.0, "behaviour", (), "offboard signal loss timeout (PX4 min 0)"),
    ("COM_OBL_RC_ACT", _I, 0, "", 0, 7, "behaviour", (4, 5), "offboard loss action: 4 Land, 5 Hold"),
    ("COM_DL_LOSS_T", _I, 10, "s", 5, 300, "behaviour", (), "GCS heartbeat loss timeout"),
    ("COM_DLL_EXCEPT", _I, 0, "", 0, 31, "behaviour", (), "bit 2: no GCS-loss action in Offboard"),
    ("COM_RCL_EXCEPT", _I, 0, "", 0, 31, "stored"),
    ("COM_RC_LOSS_T", _F, 0.5, "s", 0.0, 35.0, "stored", (), "no RC in the simulation"),
    ("COM_RC_IN_MODE", _I, 3, "", 0, 8, "stored", (), "boots 4 (no manual control): the simulation has no RC"),
    ("COM_DISARM_LAND", _F, 2.0, "s", -1.0, 20.0, "behaviour", (), "<= 0: no auto-disarm after landing"),
    ("COM_DISARM_PRFLT", _F, 10.0, "s", -1.0, 60.0, "behaviour", (), "<= 0: no auto-disarm before takeoff"),
    ("COM_FAIL_ACT_T", _F, 5.0, "s", 0.0, 25.0, "stored", (), "the simulation acts at once"),
    ("COM_LOW_BAT_ACT", _I, 0, "", 0, 3, "stored", (), "no battery model"),
    ("NAV_DLL_ACT", _I, 0, "", 0, 6, "behaviour", (0, 1, 3), "GCS loss action: 0 none, 1 Hold, 3 Land"),
    ("NAV_RCL_ACT", _I, 2, "", 1, 7, "stored"),
    # multicopter position control, takeoff, landing, missions
    ("MPC_THR_HOVER", _F, 0.5, "norm", 0.1, 0.8, "fact", (), "vehicle.hover_thrust (the airframe's)"),
    ("MPC_USE_HTE", _I, 1, "", 0, 1, "stored"),
    ("MPC_LAND_SPEED", _F, 0.7, "m/s", 0.1, 4.0, "behaviour", (), "LAND descent rate (PX4 min 0.6)"),
    ("MPC_LAND_ALT1", _F, 10.0, "m", 0.0, 122.0, "stored"),
    ("MPC_LAND_ALT2", _F, 5.0, "m", 0.0, 122.0, "stored"),
    ("MPC_LAND_CRWL", _F, 0.3, "m/s", 0.1, _BIG, "stored"),
    ("MPC_TKO_SPEED", _F, 1.5, "m/s", 1.0, 5.0, "behaviour", (), "climb rate of TAKEOFF and a mission's climb"),
    ("MPC_XY_CRUISE", _F, 5.0, "m/s", 0.5, 20.0, "behaviour", (), "mission speed (PX4 min 3)"),
    ("MPC_XY_VEL_MAX", _F, 12.0, "m/s", 0.5, 20.0, "behaviour", (), "offboard: horizontal speed limit (PX4 min 0)"),
    ("MPC_Z_VEL_MAX_UP", _F, 3.0, "m/s", 0.5, 8.0, "behaviour", (), "offboard: climb rate limit"),
    ("MPC_Z_VEL_MAX_DN", _F, 1.5, "m/s", 0.5, 4.0, "behaviour", (), "offboard: descent rate limit"),
    ("MPC_Z_V_AUTO_UP", _F, 3.0, "m/s", 0.5, 8.0, "behaviour", (), "a mission's climb rate"),
    ("MPC_Z_V_AUTO_DN", _F, 1.5, "m/s", 0.5, 4.0, "behaviour", (), "a mission's descent rate"),
    ("MPC_TILTMAX_AIR", _F, 45.0, "deg", 20.0, 89.0, "fact", (), "control.max_tilt_deg, the autopilot's limit"),
    ("MPC_ACC_HOR", _F, 3.0, "m/s^2", 2.0, 15.0, "behaviour", (), "how hard HOLD brakes when entered moving"),
    ("MPC_ACC_HOR_MAX", _F, 5.0, "m/s^2", 2.0, 15.0, "behaviour", (), "offboard: horizontal acceleration limit"),
    # PX4's position cascade flies offboard trajectory setpoints; HOLD, LAND and the mission fly the TSMC
    ("MPC_XY_P", _F, 0.95, "1/s", 0.0, 2.0, "behaviour", (), "offboard cascade (HOLD etc.: vehicle.hold_gains)"),
    ("MPC_Z_P", _F, 1.0, "1/s", 0.1, 1.5, "behaviour"),
    ("MPC_XY_VEL_P_ACC", _F, 1.8, "1/s", 1.2, 5.0, "behaviour", (), "airframe value 2.4 (tuned for its attitude loop)"),
    ("MPC_Z_VEL_P_ACC", _F, 4.0, "1/s", 2.0, 15.0, "behaviour"),
    ("MPC_XY_VEL_I_ACC", _F, 0.4, "1/s^2", 0.0, 60.0, "behaviour"),
    ("MPC_Z_VEL_I_ACC", _F, 2.0, "1/s^2", 0.2, 3.0, "behaviour"),
    ("MPC_XY_VEL_D_ACC", _F, 0.2, "", 0.1, 2.0, "behaviour"),
    ("MPC_Z_VEL_D_ACC", _F, 0.0, "", 0.0, 2.0, "behaviour"),
    ("MPC_YAWRAUTO_MAX", _F, 60.0, "deg/s", 0.0, 360.0, "stored"),
    ("MIS_TAKEOFF_ALT", _F, 2.5, "m", 0.1, 80.0, "behaviour", (), "TAKEOFF height above the ground (PX4 min 0)"),
    ("NAV_ACC_RAD", _F, 10.0, "m", 0.05, 200.0, "behaviour", (), "waypoint radius when an item gives none"),
    ("NAV_MC_ALT_RAD", _F, 0.8, "m", 0.05, 200.0, "behaviour", (), "waypoint altitude acceptance"),
    ("RTL_RETURN_ALT", _F, 60.0, "m", 0.0, 150.0, "behaviour", (), "Return climbs to it above home"),
    ("RTL_DESCEND_ALT", _F, 30.0, "m", 2.0, 100.0, "behaviour", (), "Return descends to it above home"),
    ("RTL_LAND_DELAY", _F, 0.0, "s", -1.0, 300.0, "behaviour", (), "loiter before landing; -1: for ever"),
    ("RTL_CONE_ANG", _I, 45, "deg", 0, 90, "behaviour", (0, 25, 45, 65, 80, 90), "the cone lowering the return altitude"),
    # multicopter attitude control
    ("MC_ROLL_P", _F, 6.5, "1/s", 0.0, 12.0, "stored", (), "the attitude controller is a TSMC"),
    ("MC_PITCH_P", _F, 6.5, "1/s", 0.0, 12.0, "stored"),
    ("MC_YAW_P", _F, 2.8, "1/s", 0.0, 5.0, "stored"),
    ("MC_ROLLRATE_MAX", _F, 220.0, "deg/s", 0.0, 1800.0, "fact", (), "command filter rate limit (roll)"),
    ("MC_PITCHRATE_MAX", _F, 220.0, "deg/s", 0.0, 1800.0, "fact", (), "command filter rate limit (pitch)"),
    ("MC_YAWRATE_MAX", _F, 200.0, "deg/s", 0.0, 1800.0, "fact", (), "command filter rate limit (yaw)"),
    # battery (constant: no battery model), geofence
    ("BAT1_N_CELLS", _I, 4, "", 1, 16, "fact", (), "airframe value (PX4 default 0)"),
    ("BAT1_V_CHARGED", _F, 4.05, "V", 0.0, 5.0, "stored"),
    ("BAT1_V_EMPTY", _F, 3.6, "V", 0.0, 5.0, "stored"),
    ("BAT1_CAPACITY", _F, -1.0, "mAh", -1.0, 100000.0, "stored"),
    ("BAT1_SOURCE", _I, 0, "", -1, 2, "stored"),
    ("BAT_LOW_THR", _F, 0.15, "norm", 0.12, 0.5, "stored"),
    ("BAT_CRIT_THR", _F, 0.07, "norm", 0.05, 0.25, "stored"),
    ("BAT_EMERGEN_THR", _F, 0.05, "norm", 0.03, 0.1, "stored"),
    ("GF_ACTION", _I, 2, "", 0, 5, "behaviour", (0, 1, 2, 3, 5), "on a breach: none, warn, Hold, Return, Land"),
    ("GF_MAX_HOR_DIST", _F, 0.0, "m", 0.0, 10000.0, "behaviour", (), "from home; 0: off"),
    ("GF_MAX_VER_DIST", _F, 0.0, "m", 0.0, 10000.0, "behaviour", (), "above home; 0: off"),
    # always exposed by PX4 for QGroundControl (mavlink_parameters.cpp); calibrated ids of simulated sensors
    ("CAL_ACC0_ID", _I, 1310988, "", _LO, _HI, "stored"),
    ("CAL_GYRO0_ID", _I, 1310988, "", _LO, _HI, "stored"),
    ("CAL_MAG0_ID", _I, 197388, "", _LO, _HI, "stored"),
    ("CAL_MAG0_ROT", _I, 0, "", -1, 40, "stored"),
    ("CAL_MAG1_ID", _I, 0, "", _LO, _HI, "stored"),
    ("CAL_MAG1_ROT", _I, -1, "", -1, 40, "stored"),
    ("CAL_MAG2_ID", _I, 0, "", _LO, _HI, "stored"),
    ("CAL_MAG2_ROT", _I, -1, "", -1, 40, "stored"),
    ("CAL_MAG3_ID", _I, 0, "", _LO, _HI, "stored"),
    ("CAL_MAG3_ROT", _I, -1, "", -1, 40, "stored"),
    ("SENS_BOARD_ROT", _I, 0, "", 0, 40, "stored"),
    ("SENS_BOARD_X_OFF", _F, 0.0, "deg", -_BIG, _BIG, "stored"),
    ("SENS_BOARD_Y_OFF", _F, 0.0, "deg", -_BIG, _BIG, "stored"),
    ("SENS_BOARD_Z_OFF", _F, 0.0, "deg", -_BIG, _BIG, "stored"),
    ("SENS_DPRES_OFF", _F, 0.0, "Pa", -_BIG, _BIG, "stored"),
    ("TRIG_MODE", _I, 0, "", 0, 4, "stored"),
    ("UAVCAN_ENABLE", _I, 0, "", 0, 3, "stored"),
)), key=lambda d: d.name))  # PX4 lists its parameters in name order: param_index = position here

BY_NAME: dict[str, ParamDef] = {d.name: d for d in PARAMS}
INDEX: dict[str, int] = {d.name: i for i, d in enumerate(PARAMS)}
