"""The small PX4 parameter set the sim exposes over the MAVLink parameter protocol. Pure.

Values travel as MAV_PARAM_TYPE_REAL32. Writable names map onto `Behaviour` fields; the rest are
read-only facts of the vehicle (a PARAM_SET on them is answered with the unchanged value, like PX4
answers a rejected set).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from gcs.mavlink.px4 import Px4Mode, mavlink2

from .state import Behaviour

COM_OBL_RC_ACT_LAND = 4
COM_OBL_RC_ACT_HOLD = 5
_WRITABLE = {
    "COM_OF_LOSS_T": "offboard_loss_timeout_s",
    "COM_DISARM_LAND": "disarm_after_land_s",
    "COM_DISARM_PRFLT": "disarm_preflight_s",
    "COM_DL_LOSS_T": "gcs_loss_timeout_s",
    "MPC_LAND_SPEED": "land_speed_mps",
    "MIS_TAKEOFF_ALT": "takeoff_alt_m",
}


@dataclass(frozen=True)
class Facts:
    system_id: int
    hover_thrust: float


def param_list(b: Behaviour, facts: Facts) -> list[tuple[str, float]]:
    """All parameters, in a fixed order (param_index = position)."""
    action = COM_OBL_RC_ACT_LAND if b.offboard_loss_action == Px4Mode.LAND else COM_OBL_RC_ACT_HOLD
    values = [
        ("MAV_SYS_ID", float(facts.system_id)),
        ("MAV_TYPE", float(mavlink2.MAV_TYPE_QUADROTOR)),
        ("MPC_THR_HOVER", facts.hover_thrust),
        ("COM_OBL_RC_ACT", float(action)),
        ("NAV_DLL_ACT", 0.0),  # GCS loss is reported only
    ]
    values += [(name, float(getattr(b, field))) for name, field in _WRITABLE.items()]
    return values


def set_param(b: Behaviour, name: str, value: float) -> Behaviour | None:
    """The behaviour after PARAM_SET, or None if the name is read-only / unknown or the value invalid."""
    try:
        if name == "COM_OBL_RC_ACT":
            modes = {COM_OBL_RC_ACT_LAND: Px4Mode.LAND, COM_OBL_RC_ACT_HOLD: Px4Mode.HOLD}
            if value not in modes:
                return None
            return replace(b, offboard_loss_action=modes[int(value)])
        if name in _WRITABLE:
            return replace(b, **{_WRITABLE[name]: float(value)})
    except (ValueError, TypeError):
        return None
    return None
