"""The param probes: PX4's parameter protocol through MAVSDK (get and set by type, the type check, metadata ranges
PX4 does not enforce, the whole list)."""
from __future__ import annotations

from mavsdk.plugins.param import ParamResult

from .core import Ctx, err, expect_refusal, probe


@probe("param.get_param_int")
def _(c: Ctx):
    """param.get_param_int('MAV_SYS_ID'): the INT32 1."""
    v = c.param.get_param_int("MAV_SYS_ID")
    c.check(v == 1, f"{v}")
    return f"MAV_SYS_ID = {v}"


@probe("param.get_param_float")
def _(c: Ctx):
    """param.get_param_float('MPC_XY_CRUISE'): the REAL32 PX4 default, 5.0 m/s."""
    v = c.param.get_param_float("MPC_XY_CRUISE")
    c.check(abs(v - 5.0) < 1e-6, f"{v}")
    return f"MPC_XY_CRUISE = {v:g}"


@probe("param.set_param_int")
def _(c: Ctx):
    """param.set_param_int('COM_DL_LOSS_T', 12): accepted (PARAM_VALUE echo), read back 12; restored to 10."""
    old = c.param.get_param_int("COM_DL_LOSS_T")
    try:
        c.param.set_param_int("COM_DL_LOSS_T", 12)
        v = c.param.get_param_int("COM_DL_LOSS_T")
        c.check(v == 12, f"read back {v}")
    finally:
        c.param.set_param_int("COM_DL_LOSS_T", old)
    return f"{old} -> 12 -> {old}"


@probe("param.set_param_float")
def _(c: Ctx):
    """param.set_param_float('MPC_XY_CRUISE', 4.0): accepted, read back 4.0; restored."""
    old = c.param.get_param_float("MPC_XY_CRUISE")
    try:
        c.param.set_param_float("MPC_XY_CRUISE", 4.0)
        v = c.param.get_param_float("MPC_XY_CRUISE")
        c.check(abs(v - 4.0) < 1e-6, f"read back {v}")
    finally:
        c.param.set_param_float("MPC_XY_CRUISE", old)
    return f"{old:g} -> 4 -> {old:g}"


@probe("param.set_param_wrong_type")
def _(c: Ctx):
    """param.set_param_int on the REAL32 MPC_XY_CRUISE: WRONG_TYPE (MAVSDK checks the type PX4 reported)."""
    e = expect_refusal(c.param.set_param_int, "MPC_XY_CRUISE", 4, ok=(ParamResult.WRONG_TYPE,))
    return err(e)


@probe("param.set_param_outside_metadata_range", timeout=15)
def _(c: Ctx):
    """param.set_param_float('MPC_XY_CRUISE', 25) (its metadata max is 20): PX4 stores it anyway (min/max are
    ground-station metadata, not enforced on PARAM_SET); restored."""
    old = c.param.get_param_float("MPC_XY_CRUISE")
    try:
        c.param.set_param_float("MPC_XY_CRUISE", 25.0)
        v = c.param.get_param_float("MPC_XY_CRUISE")
        c.check(abs(v - 25.0) < 1e-6, f"read back {v}")
    finally:
        try:
            c.param.set_param_float("MPC_XY_CRUISE", old)
        except Exception:  # noqa: BLE001
            pass
    return "stored 25"


@probe("param.get_all_params", timeout=20)
def _(c: Ctx):
    """param.get_all_params(): the whole list (PARAM_REQUEST_LIST), each with PX4's type (MAV_SYS_ID int, MPC_XY_CRUISE
    float), no duplicates."""
    a = c.param.get_all_params()
    ints = {p.name: p.value for p in a.int_params}
    floats = {p.name: p.value for p in a.float_params}
    n = len(a.int_params) + len(a.float_params)
    c.check(n >= 50, f"only {n} parameters")
    c.check(len(ints) + len(floats) == n and not set(ints) & set(floats), "duplicates")
    c.check(ints.get("MAV_SYS_ID") == 1 and abs(floats.get("MPC_XY_CRUISE", -1) - 5.0) < 1e-6,
            f"MAV_SYS_ID {ints.get('MAV_SYS_ID')}, MPC_XY_CRUISE {floats.get('MPC_XY_CRUISE')}")
    return f"{n} parameters ({len(ints)} int, {len(floats)} float)"
