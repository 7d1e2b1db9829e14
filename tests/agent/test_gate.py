"""The preflight gate's pure checks (gcs.agent.gate): each row passes on what a good PX4 vehicle shows, and fails
or warns, naming the value seen and the value wanted, when one fact is off."""
from __future__ import annotations

import dataclasses

import pytest

from gcs.agent.gate import GATE_PARAMS, GateFacts, GateNeeds, evaluate, flight_reach, sentence
from gcs.mavlink.px4 import mavlink2 as m
from gcs.scenario.loader import load_scenario

SC = load_scenario("configs/square4.yaml")
NEEDS = GateNeeds.of(SC, SC.agent(1), target_system=1, target_component=1)
SENSORS = m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL | m.MAV_SYS_STATUS_PREARM_CHECK
GOOD = GateFacts(heartbeat=True, autopilot=m.MAV_AUTOPILOT_PX4, vehicle_type=m.MAV_TYPE_QUADROTOR,
                 flight_sw_version=(1 << 24) | (14 << 16), position_rate_hz=100.0,
                 sensors=(SENSORS, SENSORS, SENSORS),
                 estimator_flags=m.ESTIMATOR_ATTITUDE | m.ESTIMATOR_VELOCITY_HORIZ | m.ESTIMATOR_VELOCITY_VERT
                 | m.ESTIMATOR_POS_HORIZ_REL | m.ESTIMATOR_POS_VERT_ABS,
                 gps_fix=3, gps_satellites=10, battery=1.0,
                 params={"MAV_SYS_ID": 1, "COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 5, "MPC_THR_HOVER": 0.5,
                         "COM_RC_IN_MODE": 4, "COM_DISARM_PRFLT": 10.0, "GF_ACTION": 0})


def states(facts: GateFacts, needs: GateNeeds = NEEDS) -> dict[str, str]:
    return {c.name: c.state for c in evaluate(needs, facts)}


def with_params(**p) -> GateFacts:
    return dataclasses.replace(GOOD, params={**GOOD.params, **p})


def test_a_good_px4_quadrotor_passes_every_row() -> None:
    checks = evaluate(NEEDS, GOOD)
    assert {c.state for c in checks} == {"pass"}, [c for c in checks if c.state != "pass"]
    assert {"heartbeat", "position", "health", "estimator", "battery", "MAV_SYS_ID", "COM_OF_LOSS_T",
            "COM_OBL_RC_ACT", "MPC_THR_HOVER"} <= {c.name for c in checks}
    assert sentence(checks) == ""


@pytest.mark.parametrize("facts,row,state,words", [
    (GateFacts(heartbeat=False, heartbeat_problem="heard only system 7"), "heartbeat", "fail", "system 7"),
    (dataclasses.replace(GOOD, autopilot=m.MAV_AUTOPILOT_ARDUPILOTMEGA), "heartbeat", "fail", "ArduPilot"),
    (dataclasses.replace(GOOD, vehicle_type=m.MAV_TYPE_HEXAROTOR), "heartbeat", "warn", "hexarotor"),
    (dataclasses.replace(GOOD, vehicle_type=m.MAV_TYPE_FIXED_WING), "heartbeat", "fail", "fixed_wing"),
    (dataclasses.replace(GOOD, position_rate_hz=None), "position", "fail", "no LOCAL_POSITION_NED"),
    (dataclasses.replace(GOOD, position_rate_hz=10.0), "position", "fail", "10.0 Hz"),
    (dataclasses.replace(GOOD, position_rate_hz=50.0), "position", "warn", "50.0 Hz of the 100 Hz"),
    (dataclasses.replace(GOOD, sensors=(SENSORS, SENSORS, SENSORS & ~m.MAV_SYS_STATUS_PREARM_CHECK)), "health",
     "fail", "pre-arm checks"),
    (dataclasses.replace(GOOD, estimator_flags=m.ESTIMATOR_ATTITUDE), "estimator", "fail", "lacks"),
    (dataclasses.replace(GOOD, battery=0.2), "battery", "fail", "20 %"),
    (dataclasses.replace(GOOD, battery=0.4), "battery", "warn", "40 %"),
    (with_params(MAV_SYS_ID=2), "MAV_SYS_ID", "fail", "MAV_SYS_ID is 2"),
    (with_params(COM_OF_LOSS_T=5.0), "COM_OF_LOSS_T", "fail", "5 s"),
    (with_params(COM_OBL_RC_ACT=0), "COM_OBL_RC_ACT", "fail", "COM_OBL_RC_ACT is 0"),
    (with_params(MPC_THR_HOVER=0.7), "MPC_THR_HOVER", "fail", "0.7"),
    (with_params(MPC_THR_HOVER=0.58), "MPC_THR_HOVER", "warn", "0.58"),
    (with_params(COM_RC_IN_MODE=0), "COM_RC_IN_MODE", "warn", "manual control"),
    (with_params(COM_DISARM_PRFLT=0.5), "COM_DISARM_PRFLT", "warn", "0.5 s"),
    (with_params(GF_ACTION=1, GF_MAX_HOR_DIST=1.5, GF_MAX_VER_DIST=100.0), "geofence", "fail", "GF_MAX_HOR_DIST 1.5 m"),
    (with_params(GF_ACTION=1, GF_MAX_HOR_DIST=100.0, GF_MAX_VER_DIST=1.0), "geofence", "fail", "GF_MAX_VER_DIST 1 m"),
])
def test_one_bad_fact_turns_its_row_and_the_sentence_names_it(facts, row, state, words) -> None:
    checks = {c.name: c for c in evaluate(NEEDS, facts)}
    assert checks[row].state == state, checks[row]
    assert words in checks[row].sentence + " " + checks[row].seen, checks[row]
    others = {n: c.state for n, c in checks.items() if n != row and c.state != "pass"}
    if facts.heartbeat:  # one fact off: the other rows still pass
        assert others == {}, others


def test_an_unread_needed_parameter_refuses_and_an_unread_optional_one_warns() -> None:
    facts = dataclasses.replace(GOOD, params={k: v for k, v in GOOD.params.items()
                                              if k not in ("COM_OF_LOSS_T", "COM_RC_IN_MODE")})
    s = states(facts)
    assert (s["COM_OF_LOSS_T"], s["COM_RC_IN_MODE"]) == ("fail", "warn")


def test_the_offboard_loss_action_follows_the_scenario() -> None:
    land = dataclasses.replace(NEEDS, offboard_loss_action="land")
    assert states(with_params(COM_OBL_RC_ACT=4), land)["COM_OBL_RC_ACT"] == "pass"
    assert states(with_params(COM_OBL_RC_ACT=5), land)["COM_OBL_RC_ACT"] == "fail"


def test_the_global_frame_needs_a_3d_fix_and_a_global_estimate() -> None:
    glob = dataclasses.replace(NEEDS, frame="global")
    s = states(dataclasses.replace(GOOD, gps_fix=2), glob)
    assert s["gps"] == "fail" and s["estimator"] == "fail"  # a relative horizontal position is not enough
    flags = GOOD.estimator_flags | m.ESTIMATOR_POS_HORIZ_ABS
    assert states(dataclasses.replace(GOOD, estimator_flags=flags), glob)["gps"] == "pass"


def test_the_flights_reach_is_the_slot_farthest_from_the_spawn_point() -> None:
    horizontal, up = flight_reach(SC, SC.agent(1))
    # square4: agent 1 spawns under its slot f_1 + p0(0) = (4, 1); p0 is a 1 m circle at 3 m: at most 2 m away
    assert 1.9 < horizontal <= 2.0 + 1e-9 and up == pytest.approx(3.0)


def test_every_parameter_the_gate_reads_is_one_px4_has() -> None:
    from simvehicle.param_table import PARAMS  # the PX4 parameter table the simulated vehicle serves
    assert set(GATE_PARAMS) <= {p.name for p in PARAMS}
