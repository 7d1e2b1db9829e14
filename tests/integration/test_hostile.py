"""A square4 flight under hostile input: generated garbage, truncated, oversized (MiB), NaN, +-1e308 and
wrongly typed samples on every key the agents and the launcher listen to, and foreign MAVLink frames to
every agent's port. The flight passes, no setpoint is ever non-finite, nothing crashes."""
from __future__ import annotations

import json
import math
import socket
import threading
import time

import numpy as np
import yaml

from gcs.bus import keys
from gcs.bus.session import SessionSpec, open_session
from gcs.scenario import load_scenario

from .conftest import processes_mentioning, scenario_copy, wait_for
from .fuzz import hostile_frames, hostile_payloads

FLIGHT_S = 12.0
SEED = 20261216
KEY_KINDS = ("estimate", "leader", "status", "ack", "start", "topology")


def _flood(cfg, stop: threading.Event, sent: dict) -> None:
    sc = load_scenario(cfg)
    rng = np.random.default_rng(SEED)
    sid, ids = sc.swarm_id, sc.ids
    targets = {"leader": [keys.leader(sid)], "start": [keys.start(sid)], "topology": [keys.topology(sid)],
               "estimate": [keys.estimate(sid, i) for i in ids], "status": [keys.status(sid, i) for i in ids],
               "ack": [keys.topology_ack(sid, i) for i in ids]}
    spec = SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{sc.zenoh.launcher_port}",))
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with open_session(spec) as session:
        while not stop.is_set():
            for kind in KEY_KINDS:
                for key in targets[kind]:
                    for payload in hostile_payloads(rng, kind, 2):
                        session.put(key, payload)
                        sent["zenoh"] += 1
            for reply in session.get(keys.topology_propose(sid), payload=rng.bytes(100), timeout=0.2):
                sent["queries"] += 1 if reply is not None else 0
            for aid in ids:  # to where the agent listens for its vehicle
                for frame in hostile_frames(rng, aid, 10):
                    udp.sendto(frame, ("127.0.0.1", sc.endpoints(aid).gcs_port))
                    sent["mavlink"] += 1
            time.sleep(0.05)
    udp.close()


def sc_criteria(cfg) -> float:
    return load_scenario(cfg).criteria.steady_max_m


def _setpoints(tlog):
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog))
    out = []
    while (m := log.recv_match(type="SET_ATTITUDE_TARGET")) is not None:
        out.append((list(m.q), m.thrust))
    log.close()
    return out


def test_a_flight_under_hostile_input_passes_and_never_sends_a_bad_setpoint(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", str(FLIGHT_S), "--run-dir", str(run_dir), marker=str(cfg))
    assert wait_for(lambda: "formation control engaged" in
                    ((run_dir / "logs" / "agent-1.log").read_text() if (run_dir / "logs" / "agent-1.log").exists()
                     else ""), 40)
    stop, sent = threading.Event(), {"zenoh": 0, "queries": 0, "mavlink": 0}
    flood = threading.Thread(target=_flood, args=(cfg, stop, sent))
    flood.start()
    try:
        out, err = p.communicate(timeout=150)
    finally:
        stop.set()
        flood.join(10)
    assert p.returncode == 0, out[-4000:] + err[-4000:]
    assert sent["zenoh"] > 500 and sent["mavlink"] > 500
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["passed"] and not summary["crashed"] and set(summary["agent_exit_codes"].values()) == {0}
    for a in summary["agents"]:
        # The flood (MiB samples on every key, ~20 rounds a second) shares this 2-core machine with the swarm:
        # the flight meets the scenario's criteria (summary["passed"]) and no sample stalls a tick for long.
        assert a["steady_max_m"] <= sc_criteria(cfg), a
        assert a["loop_period_p99_ms"] < 20.0, a
        facts = json.loads((run_dir / f"agent_{a['id']}.json").read_text())
        assert facts["dropped_messages"] > 50 and facts["mavlink"]["foreign_source"] > 10, facts
        sps = _setpoints(run_dir / f"agent_{a['id']}.tlog")
        assert len(sps) > 500
        for q, thrust in sps:  # every setpoint that left: finite, unit, in range
            assert all(math.isfinite(c) for c in q) and abs(math.sqrt(sum(c * c for c in q)) - 1) < 1e-3
            assert math.isfinite(thrust) and 0.0 <= thrust <= 1.0
    assert summary["dropped_status_samples"] > 50  # the launcher counted what it refused
    assert processes_mentioning(str(cfg)) == []
    yaml.safe_load((run_dir / "scenario.yaml").read_text())  # the run directory is intact
