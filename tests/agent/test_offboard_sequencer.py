import numpy as np

from gcs.agent.offboard import OffboardSequencer, Phase
from gcs.agent.vehicle_view import VehicleView
from gcs.mavlink.px4 import Px4Mode, mavlink2


def view(**kw):
    v = VehicleView(origin_enu_m=np.zeros(3))
    for k, val in kw.items():
        setattr(v, k, val)
    return v


def test_full_sequence_with_retries():
    seq = OffboardSequencer(prestream_s=1.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(mode=Px4Mode.HOLD)
    assert seq.update(0.0, v) == [] and seq.phase is Phase.PRESTREAM
    seq.update(1.0, v)
    assert seq.phase is Phase.ARMING
    cmds = seq.update(1.01, v)
    assert [c.command for c in cmds] == [mavlink2.MAV_CMD_COMPONENT_ARM_DISARM]
    assert seq.update(1.2, v) == []  # retry only after 0.5 s
    assert len(seq.update(1.6, v)) == 1
    v.armed = True
    seq.update(1.7, v)
    assert seq.phase is Phase.ENGAGING
    (cmd,) = seq.update(1.71, v)
    assert cmd.command == mavlink2.MAV_CMD_DO_SET_MODE and cmd.params[1:3] == (6.0, 0.0)
    assert int(cmd.params[0]) & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    v.mode = Px4Mode.OFFBOARD
    seq.update(1.8, v)
    assert seq.engaged
    seq.request_land(5.0)
    (cmd,) = seq.update(5.0, v)
    assert cmd.params[1:3] == (4.0, 6.0)
    v.mode = Px4Mode.LAND
    assert seq.update(5.1, v) == []
    v.armed = False
    seq.update(6.0, v)
    assert seq.phase is Phase.DONE


def test_gives_up_after_max_attempts():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, max_attempts=3, phase=Phase.PRESTREAM)
    v = view()
    t = 0.0
    while seq.phase is not Phase.FAILED and t < 10:
        seq.update(t, v)
        t += 0.1
    assert seq.phase is Phase.FAILED and "arm" in seq.failure


def heartbeat(v, mode, status=mavlink2.MAV_STATE_ACTIVE):
    """The view after one more HEARTBEAT reporting `mode` (what VehicleView's handler does)."""
    v.mode_streak = v.mode_streak + 1 if mode is v.mode else 1
    v.mode, v.system_status = mode, status
    v.heartbeat_count += 1


def test_leaving_offboard_in_flight_is_a_failure_once_it_persists():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(armed=True)
    heartbeat(v, Px4Mode.OFFBOARD)
    seq.update(0.0, v)
    seq.update(0.1, v)
    assert seq.engaged
    heartbeat(v, Px4Mode.POSCTL)  # one heartbeat says so: not yet
    seq.update(0.2, v)
    assert seq.engaged
    heartbeat(v, Px4Mode.POSCTL)  # the next one too: an operator took over
    seq.update(1.2, v)
    assert seq.phase is Phase.FAILED and "POSCTL" in seq.failure


def test_an_offboard_loss_failsafe_is_an_outage_and_the_agent_resumes():
    seq = OffboardSequencer(prestream_s=1.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(armed=True)
    heartbeat(v, Px4Mode.OFFBOARD)
    for t in (0.0, 1.0, 1.1):
        seq.update(t, v)
    assert seq.engaged
    heartbeat(v, Px4Mode.HOLD, mavlink2.MAV_STATE_CRITICAL)  # PX4's failsafe
    heartbeat(v, Px4Mode.HOLD, mavlink2.MAV_STATE_CRITICAL)
    seq.update(2.0, v, link_ok=True)
    assert seq.phase is Phase.OUTAGE and not seq.streaming and len(seq.outages) == 1
    seq.update(2.1, v, link_ok=True)
    assert seq.phase is Phase.PRESTREAM and seq.streaming  # back: setpoints first, then OFFBOARD
    seq.update(2.3, v)
    assert seq.phase is Phase.PRESTREAM  # a resume streams RESUME_PRESTREAM_S (0.3 s), not prestream_s (1 s)
    seq.update(2.45, v)
    (cmd,) = seq.update(2.5, v)
    assert cmd.command == mavlink2.MAV_CMD_DO_SET_MODE and cmd.params[1:3] == (6.0, 0.0)
    v.acks[mavlink2.MAV_CMD_DO_SET_MODE] = (mavlink2.MAV_RESULT_ACCEPTED, 2.55)  # the ACK is enough
    seq.update(3.4, v)
    assert seq.engaged and seq.outages[0].resumed == 3.4
    heartbeat(v, Px4Mode.HOLD, mavlink2.MAV_STATE_CRITICAL)  # a stale report from before the switch
    seq.update(3.5, v)
    assert seq.engaged


def test_after_a_silent_link_the_mode_is_asked_for_and_hold_policy_leaves_the_vehicle_holding():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, resume="hold", phase=Phase.PRESTREAM)
    v = view(armed=True)
    heartbeat(v, Px4Mode.OFFBOARD)
    seq.update(0.0, v)
    seq.update(0.1, v)
    seq.link_lost(0.6, "nothing from the vehicle")
    assert seq.phase is Phase.OUTAGE and seq.outages[0].start == 0.6
    assert seq.update(1.7, v, link_ok=False) == []
    (ask,) = seq.update(2.7, v, link_ok=True)  # back, but its last HEARTBEAT predates the outage
    assert ask.command == mavlink2.MAV_CMD_REQUEST_MESSAGE and ask.params[0] == mavlink2.MAVLINK_MSG_ID_HEARTBEAT
    heartbeat(v, Px4Mode.HOLD, mavlink2.MAV_STATE_CRITICAL)
    seq.update(2.8, v, link_ok=True)
    assert seq.phase is Phase.OUTAGE and seq.outages[0].link_back == 2.7 and seq.outages[0].vehicle_hold == 2.8


def test_a_short_outage_resumes_at_once_if_the_vehicle_never_left_offboard():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(armed=True)
    heartbeat(v, Px4Mode.OFFBOARD)
    seq.update(0.0, v)
    seq.update(0.1, v)
    seq.link_lost(0.6, "nothing from the vehicle")
    seq.update(0.7, v, link_ok=False)
    heartbeat(v, Px4Mode.OFFBOARD)
    seq.update(0.9, v, link_ok=True)
    assert seq.engaged and seq.outages[0].resumed == 0.9


def test_an_acknowledged_command_is_not_sent_again_while_its_effect_is_awaited():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view()
    seq.update(0.0, v)
    assert len(seq.update(0.1, v)) == 1  # ARM
    v.acks[mavlink2.MAV_CMD_COMPONENT_ARM_DISARM] = (mavlink2.MAV_RESULT_ACCEPTED, 0.15)
    assert seq.update(0.7, v) == [] and seq.update(2.0, v) == []  # acknowledged: wait for the heartbeat
    assert seq.update(3.2, v) == [] and seq.phase is Phase.FAILED  # accepted, no effect: not armed again
    assert "accepted ARM and is not armed 3 s later" in seq.failure


def test_takes_over_an_armed_vehicle_without_arming():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(armed=True, mode=Px4Mode.HOLD)
    seq.update(0.0, v)
    seq.update(0.0, v)
    assert seq.phase is Phase.ENGAGING


def test_malformed_topology_inputs_are_refused_not_raised():
    import pytest

    from gcs.control.graph import Graph
    from gcs.scenario.topology import TopologyDoc, TopologyError, apply_edit, build

    doc = TopologyDoc(1, Graph(np.zeros((4, 4)) + np.eye(4)[[1, 2, 3, 0]], np.array([1.0, 0, 0, 0])))
    for edit in ({"cut": 5}, {"link": "x"}, {"leader": ["a"]}, {"W": [[1e400] * 4] * 4}, {"W": [[0, 1]]}, {"cut": [[1]]}):
        with pytest.raises(TopologyError):  # as the launcher's service validates a proposal
            build(apply_edit(doc, edit), (1, 2, 3, 4), version=2, force=True)
    for payload in (b"[" * 100_000, b'{"version": 2, "W": [[' + b"9" * 400 + b']], "B": [1]}', b"{}", b"[]"):
        with pytest.raises(TopologyError):
            TopologyDoc.from_json(payload, (1, 2, 3, 4))


def test_a_vehicle_that_disarms_before_offboard_fails_at_once_with_what_it_said():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(mode=Px4Mode.HOLD, armed=True, armed_streak=3)
    seq.update(0.0, v)
    assert seq.phase is Phase.ENGAGING
    v.armed, v.armed_streak = False, 1  # one HEARTBEAT says disarmed: not yet
    seq.update(0.1, v)
    assert seq.phase is Phase.ENGAGING
    v.armed_streak = 2
    v.texts.append((0.1, mavlink2.MAV_SEVERITY_WARNING, "Disarmed: no takeoff after arming"))
    assert seq.update(0.2, v) == []  # no ARM again: the rest of the swarm would wait armed on the ground
    assert seq.phase is Phase.FAILED and "disarmed before it entered OFFBOARD" in seq.failure
    assert "(it said: Disarmed: no takeoff after arming)" in seq.failure


def test_an_accepted_arm_that_never_shows_armed_fails_instead_of_arming_again():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(mode=Px4Mode.HOLD)
    seq.update(0.0, v)
    assert [c.command for c in seq.update(0.01, v)] == [mavlink2.MAV_CMD_COMPONENT_ARM_DISARM]
    v.acks[mavlink2.MAV_CMD_COMPONENT_ARM_DISARM] = (mavlink2.MAV_RESULT_ACCEPTED, 0.05)
    v.texts.append((0.2, mavlink2.MAV_SEVERITY_WARNING, "Disarmed: no takeoff after arming"))
    assert seq.update(1.0, v) == [] and seq.phase is Phase.ARMING  # its effect is awaited
    assert seq.update(3.1, v) == []
    assert seq.phase is Phase.FAILED and "(it said: Disarmed: no takeoff after arming)" in seq.failure


def test_a_vehicle_left_in_land_mode_is_switched_to_hold_before_it_is_armed():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(mode=Px4Mode.LAND)  # where its last flight left it: arming now would disarm at once
    seq.update(0.0, v)
    (cmd,) = seq.update(0.01, v)
    assert cmd.command == mavlink2.MAV_CMD_DO_SET_MODE and cmd.params[1:3] == Px4Mode.HOLD.value
    v.mode = Px4Mode.HOLD
    (cmd,) = seq.update(1.0, v)
    assert cmd.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


def test_one_failsafe_heartbeat_in_settled_flight_starts_the_resume_a_frozen_agent_notices_at_once():
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    v = view(armed=True)
    heartbeat(v, Px4Mode.OFFBOARD)
    seq.update(0.0, v)
    seq.update(0.1, v)
    assert seq.engaged
    heartbeat(v, Px4Mode.HOLD, mavlink2.MAV_STATE_CRITICAL)  # the agent was paused: the vehicle failed over
    seq.update(5.0, v, link_ok=True)
    assert seq.phase is Phase.OUTAGE and len(seq.outages) == 1  # one heartbeat is enough: it is unmistakable
    seq2 = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.PRESTREAM)
    w = view(armed=True)
    heartbeat(w, Px4Mode.OFFBOARD)
    seq2.update(0.0, w)
    seq2.update(0.1, w)
    heartbeat(w, Px4Mode.POSCTL)  # any other mode must persist over two
    seq2.update(5.0, w)
    assert seq2.engaged
