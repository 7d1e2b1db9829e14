"""PX4 parameters over the parameter protocol, with a pymavlink client on the in-process vehicle."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from gcs.mavlink.px4 import Px4Mode, mavlink2
from simvehicle.param_table import BY_NAME, INT32, PARAMS, REAL32
from simvehicle.params import HASH_CHECK, encode
from simvehicle.state import Behaviour, FlightState

from .inproc import InProcessVehicle

M = mavlink2


def _int(v: float) -> int:
    return struct.unpack("<i", struct.pack("<f", v))[0]


def _wire_int(i: int) -> float:
    return struct.unpack("<f", struct.pack("<i", i))[0]


@pytest.fixture
def v():
    ip = InProcessVehicle(agent=3)
    yield ip
    ip.close()


def test_the_table_is_sorted_typed_like_px4_and_every_value_travels_bytewise() -> None:
    names = [d.name for d in PARAMS]
    assert names == sorted(names) and len(names) == len(set(names)) >= 80
    for name in ("MAV_SYS_ID", "MAV_TYPE", "COM_OBL_RC_ACT", "NAV_DLL_ACT", "COM_DL_LOSS_T", "SYS_AUTOSTART",
                 "CAL_ACC0_ID", "COM_RC_IN_MODE", "BAT1_N_CELLS"):
        assert BY_NAME[name].type == INT32, name
    for name in ("COM_OF_LOSS_T", "MPC_LAND_SPEED", "MPC_XY_VEL_MAX", "RTL_RETURN_ALT", "MIS_TAKEOFF_ALT"):
        assert BY_NAME[name].type == REAL32, name
    for d in PARAMS:
        wire = encode(d, d.default)
        packed = struct.unpack("<f", struct.pack("<f", wire))[0]  # what pymavlink puts on the wire
        assert (_int(packed) if d.type == INT32 else packed) == pytest.approx(d.default), d.name


def test_request_list_sends_the_hash_then_every_parameter_in_index_order(v: InProcessVehicle) -> None:
    v.send(v.mav.param_request_list_encode(target_system=3, target_component=1))
    got = [m for m in v.run(0.2) if m.get_type() == "PARAM_VALUE"]
    assert got[0].param_id == HASH_CHECK and got[0].param_index == 65535
    assert got[0].param_type == M.MAV_PARAM_TYPE_UINT32
    values = got[1:]
    assert [m.param_index for m in values] == list(range(len(PARAMS)))
    assert all(m.param_count == len(PARAMS) for m in values)
    by_name = {m.param_id: m for m in values}
    assert by_name["MAV_SYS_ID"].param_type == M.MAV_PARAM_TYPE_INT32 and _int(by_name["MAV_SYS_ID"].param_value) == 3
    assert by_name["COM_OF_LOSS_T"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert by_name["COM_OF_LOSS_T"].param_value == 1.0
    assert _int(by_name["COM_OBL_RC_ACT"].param_value) == 5  # the scenario's hold
    assert by_name["MPC_THR_HOVER"].param_value == 0.5


def test_a_cached_hash_stops_the_list(v: InProcessVehicle) -> None:
    v.send(v.mav.param_request_list_encode(target_system=3, target_component=1))
    v.step()
    v.send(v.mav.param_set_encode(3, 1, HASH_CHECK.encode(), 0.0, M.MAV_PARAM_TYPE_UINT32))
    sent = [m for m in v.run(0.2) if m.get_type() == "PARAM_VALUE"]
    assert len(sent) + len(v.inbox) < len(PARAMS)


@pytest.mark.parametrize("value, ptype", [(math.inf, M.MAV_PARAM_TYPE_REAL32), (math.nan, M.MAV_PARAM_TYPE_REAL32),
                                          (-1.0, M.MAV_PARAM_TYPE_REAL32), (0.0, M.MAV_PARAM_TYPE_REAL32),
                                          (_wire_int(1), M.MAV_PARAM_TYPE_INT32)])
def test_a_refused_set_is_answered_with_the_current_value_and_counted(v: InProcessVehicle, value, ptype) -> None:
    v.send(v.mav.param_set_encode(3, 1, b"COM_OF_LOSS_T", value, ptype))
    answer = v.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OF_LOSS_T")
    assert answer.param_value == 1.0 and answer.param_type == M.MAV_PARAM_TYPE_REAL32
    assert v.vehicle.fsm.behaviour.offboard_loss_timeout_s == 1.0
    assert v.vehicle.server.rejected["bad_param"] == 1
    # The offboard-loss failsafe still fires 1 s after the last setpoint.
    fsm = v.vehicle.fsm
    v.send(v.mav.set_attitude_target_encode(0, 3, 1, 7, [1.0, 0, 0, 0], 0, 0, 0, 0.0))
    v.step()
    assert fsm.request_arm(v.t, True) == 0 and fsm.request_mode(v.t, Px4Mode.OFFBOARD) == 0
    v.run(1.2)
    assert fsm.mode == Px4Mode.HOLD and fsm.failsafe


def test_a_value_outside_the_range_metadata_is_stored_as_px4_stores_it(v: InProcessVehicle) -> None:
    v.send(v.mav.param_set_encode(3, 1, b"MPC_XY_CRUISE", 25.0, M.MAV_PARAM_TYPE_REAL32))  # PX4's range: 3..20
    assert v.wait_for("PARAM_VALUE", lambda m: m.param_id == "MPC_XY_CRUISE").param_value == 25.0
    assert v.vehicle.fsm.behaviour.cruise_speed_mps == 25.0 and v.vehicle.server.rejected["bad_param"] == 0


def test_unknown_names_get_param_error(v: InProcessVehicle) -> None:
    v.send(v.mav.param_set_encode(3, 1, b"NOT_A_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32))
    err = v.wait_for("PARAM_ERROR")
    assert err.param_id == "NOT_A_PARAM" and err.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST
    assert (err.target_system, err.target_component) == (245, 190)
    v.send(v.mav.param_request_read_encode(3, 1, b"NOR_THIS", -1))
    assert v.wait_for("PARAM_ERROR").param_id == "NOR_THIS"
    v.send(v.mav.param_request_read_encode(3, 1, b"", 5000))
    assert v.wait_for("PARAM_ERROR").param_index == 5000


def test_int32_sets_change_behaviour_and_read_back_bytewise(v: InProcessVehicle) -> None:
    v.send(v.mav.param_set_encode(3, 1, b"COM_OBL_RC_ACT", _wire_int(4), M.MAV_PARAM_TYPE_INT32))
    assert _int(v.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT").param_value) == 4
    assert v.vehicle.fsm.behaviour.offboard_loss_action == Px4Mode.LAND
    v.send(v.mav.param_set_encode(3, 1, b"COM_OBL_RC_ACT", _wire_int(0), M.MAV_PARAM_TYPE_INT32))  # Position: no RC here
    assert _int(v.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT").param_value) == 4
    v.send(v.mav.param_set_encode(3, 1, b"COM_OBL_RC_ACT", 5.0, M.MAV_PARAM_TYPE_REAL32))  # wrong type
    assert _int(v.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_OBL_RC_ACT").param_value) == 4
    v.send(v.mav.param_set_encode(3, 1, b"MPC_LAND_SPEED", 1.2, M.MAV_PARAM_TYPE_REAL32))
    assert v.wait_for("PARAM_VALUE", lambda m: m.param_id == "MPC_LAND_SPEED").param_value == pytest.approx(1.2)
    assert v.vehicle.fsm.behaviour.land_speed_mps == pytest.approx(1.2)
    v.send(v.mav.param_set_encode(3, 1, b"COM_DISARM_LAND", -1.0, M.MAV_PARAM_TYPE_REAL32))
    v.wait_for("PARAM_VALUE", lambda m: m.param_id == "COM_DISARM_LAND")
    assert v.vehicle.fsm.behaviour.disarm_after_land_s == math.inf
    v.send(v.mav.param_set_encode(3, 1, b"MPC_THR_HOVER", 0.6, M.MAV_PARAM_TYPE_REAL32))  # the airframe's: read-only
    assert v.wait_for("PARAM_VALUE", lambda m: m.param_id == "MPC_THR_HOVER").param_value == 0.5
    v.send(v.mav.param_request_read_encode(3, 1, b"MAV_SYS_ID", -1))
    assert _int(v.wait_for("PARAM_VALUE", lambda m: m.param_id == "MAV_SYS_ID").param_value) == 3


def test_mav_fwdextsp_zero_ignores_attitude_setpoints(v: InProcessVehicle) -> None:
    v.send(v.mav.param_set_encode(3, 1, b"MAV_FWDEXTSP", _wire_int(0), M.MAV_PARAM_TYPE_INT32))
    v.wait_for("PARAM_VALUE", lambda m: m.param_id == "MAV_FWDEXTSP")
    v.send(v.mav.set_attitude_target_encode(0, 3, 1, 7, [1.0, 0, 0, 0], 0, 0, 0, 0.3))
    v.step()
    assert v.vehicle.fsm.setpoint is None


def test_gcs_loss_action_and_its_offboard_exception() -> None:
    def flying(**kw) -> FlightState:
        f = FlightState(Behaviour(gcs_loss_timeout_s=5.0, **kw), boot_s=0.0)
        f.update(0.0, True, np.zeros(3), 0.0)
        f.on_gcs_heartbeat(0.0)
        assert f.request_arm(0.0, True) == 0
        f.update(1.0, False, np.array([0.0, 0.0, 2.0]), 0.0)
        return f

    f = flying(gcs_loss_action=Px4Mode.HOLD)
    f.update(6.0, False, np.array([0.0, 0.0, 2.0]), 0.0)
    assert f.gcs_lost and f.mode == Px4Mode.HOLD and f.failsafe
    f = flying(gcs_loss_action=Px4Mode.LAND, gcs_loss_spares_offboard=True)
    f.mode = Px4Mode.OFFBOARD
    f.on_setpoint(type("Sp", (), {"time_s": 6.0})())  # a fresh setpoint: only the GCS is lost
    f.update(6.0, False, np.array([0.0, 0.0, 2.0]), 0.0)
    assert f.gcs_lost and f.mode == Px4Mode.OFFBOARD and not f.failsafe
