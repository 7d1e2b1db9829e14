"""The web view's messages and requests (pure)."""
import json

import numpy as np
import pytest

from gcs.bus.messages import TopologyStatus
from gcs.control.graph import Graph
from gcs.scenario.topology import TopologyDoc, TopologyError
from gcs.web.view import (AgentView, EditRecord, Frame, Playback, TopologyView, WebRequestError, acknowledged,
                          parse_command, parse_edit)

RING = Graph.of([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0]], [0, 0, 1, 0], (1, 2, 3, 4))


def status(version=2, applied=None, latency=None, alive=(1, 2, 3, 4)):
    return TopologyStatus(TopologyDoc(version, RING), applied or {}, latency or {},
                          {"agent": list(alive), "vehicle": list(alive), "leader": [0]},
                          {"agent": [i for i in (1, 2, 3, 4) if i not in alive], "vehicle": [], "leader": []},
                          [], [])


@pytest.mark.parametrize("body, edit, force", [
    (b'{"edit": {"leader": [3]}}', {"leader": [3]}, False),
    (b'{"edit": {"cut": [[1, 2]]}, "force": true}', {"cut": [[1, 2]]}, True),
    (json.dumps({"text": "scenario: ../square4.yaml\nB: [0, 0, 1, 0]\n"}).encode(), {"B": [0, 0, 1, 0]}, False),
    (json.dumps({"text": '{"link": [[1, 3, 0.5]]}'}).encode(), {"link": [[1, 3, 0.5]]}, False),
])
def test_edits_from_the_page_become_the_edits_gcs_topology_sends(body, edit, force):
    assert parse_edit(body) == (edit, force)


@pytest.mark.parametrize("body, error, message", [
    (b"not json", WebRequestError, "not JSON"),
    (b'{"edit": {}, "text": ""}', WebRequestError, 'either "edit"'),
    (b'{"edit": {"leader": [3]}, "force": "yes"}', WebRequestError, "force must be"),
    (b'{"sudo": true}', WebRequestError, "expected a JSON object"),
    (json.dumps({"text": "- just\n- a list\n"}).encode(), TopologyError, "expected a mapping"),
    (json.dumps({"text": "W: [1, 2\n"}).encode(), TopologyError, "not YAML or JSON"),
])
def test_bad_edit_requests_are_refused_with_a_reason(body, error, message):
    with pytest.raises(error, match=message):
        parse_edit(body)


def test_commands_are_land_or_hold_only():
    assert parse_command(b'{"command": "land"}') == "land"
    assert parse_command(b'{"command": "hold"}') == "hold"
    with pytest.raises(WebRequestError, match="expected 'land' or 'hold'"):
        parse_command(b'{"command": "disarm"}')


def test_an_edit_is_acknowledged_when_every_expected_agent_runs_its_version():
    edit = EditRecord(version=2, requested_wall=100.0, published_wall=100.010, expected=(1, 2, 3))
    partial = status(applied={1: 2, 2: 2, 3: 1}, latency={1: 5.0, 2: 8.0})
    assert acknowledged(edit, partial).to_all_acks_ms is None
    full = status(applied={1: 2, 2: 2, 3: 2, 4: 1}, latency={1: 5.0, 2: 8.0, 3: 20.0})  # 4 was not alive at the edit
    done = acknowledged(edit, full)
    assert done.to_all_acks_ms == pytest.approx(30.0)  # 10 ms to publication + the last ack 20 ms later
    assert acknowledged(edit, status(version=3, applied={1: 3, 2: 3, 3: 3})).to_all_acks_ms is None  # superseded


def test_topology_message_lists_edges_as_receiver_sender_weight_and_the_pins():
    msg = json.loads(TopologyView(status(applied={1: 2}, latency={1: 4.26}, alive=(1, 2, 3))).encode())
    assert msg["reachable"] and msg["version"] == 2
    assert sorted((e["to"], e["from"], e["w"]) for e in msg["edges"]) == [(1, 2, 1), (2, 3, 1), (3, 4, 1), (4, 1, 1)]
    assert msg["pins"] == [{"to": 3, "b": 1.0}]
    assert msg["applied"] == {"1": 2} and msg["latency_ms"] == {"1": 4.3}
    assert msg["lost"]["agent"] == [4]
    gone = json.loads(TopologyView(None, "no answer on swarm/x/topology/status").encode())
    assert not gone["reachable"] and "no answer" in gone["error"]


def test_frames_round_to_millimetres_and_carry_no_nan():
    a = AgentView(id=1, seq=7, t=1.23456, p=[1.00049, 2.0, float("nan")], p_hat=[0, 0, 0],
                  slot=np.array([4.0, 0.0, 3.0]), form_m=0.012345, obs_m=float("inf"), mode="OFFBOARD", armed=True,
                  phase="flying", loop_hz=99.96, topology_version=2)
    d = json.loads(Frame(3, 1.5, None, [0.1234, 0, 3], (a.as_dict(),)).encode())
    assert d["agents"][0]["p"] == [1.0, 2.0, None] and d["agents"][0]["obs"] is None
    assert d["agents"][0]["form"] == 0.0123 and d["agents"][0]["hz"] == 100.0 and d["flight_t"] is None


def test_playback_plays_stops_at_the_end_seeks_within_the_run_and_restarts():
    rng = (-2.0, 10.0)
    p = Playback(-2.0).advance(0.5, rng)
    assert p.t == pytest.approx(-1.5) and p.playing
    p, sought = p.control({"type": "seek", "t": 99}, rng)
    assert sought and p.t == 10.0
    assert not p.advance(0.05, rng).playing
    p, restarted = Playback(10.0, playing=False).control({"type": "play", "on": True}, rng)
    assert restarted and p.t == -2.0 and p.playing
    p, _ = p.control({"type": "speed", "x": 4}, rng)
    assert p.advance(0.5, rng).t == pytest.approx(0.0)
    for bad in ({"type": "seek", "t": "x"}, {"type": "speed", "x": 1000}, {"type": "rm"}, {"type": "play", "on": 1}):
        assert p.control(bad, rng) == (p, False)
