"""`gcs up --foxglove`: a Foxglove WebSocket client subscribes during a real flight and receives the agents' poses
and states, in Foxglove's schemas; after the flight the run directory holds run.mcap and a ULog per vehicle."""
from __future__ import annotations

import json

import numpy as np
import pytest

from .conftest import processes_mentioning, scenario_copy, tcp_port, wait_for
from .foxglove_client import collect

pytestmark = pytest.mark.integration
mcap_reader = pytest.importorskip("mcap.reader")


def test_a_foxglove_client_sees_the_swarm_fly(tmp_path, launch):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    port = tcp_port()
    p = launch("up", str(cfg), "--duration", "6", "--run-dir", str(run_dir), "--foxglove", f"127.0.0.1:{port}",
               marker=str(cfg))
    assert wait_for(lambda: (run_dir / "logs" / "foxglove.log").exists() and "ws://" in
                    (run_dir / "logs" / "foxglove.log").read_text(), 60)
    advertised, got = collect(f"ws://127.0.0.1:{port}", ["/agent/1/pose", "/agent/3/state", "/scene"], 10, 60)
    out, err = p.communicate(timeout=90)
    assert p.returncode == 0, (out[-2000:], err[-2000:])
    assert advertised["/agent/1/pose"]["schemaName"] == "foxglove.PoseInFrame"
    assert advertised["/agent/1/pose"]["encoding"] == "protobuf"
    assert advertised["/scene"]["schemaName"] == "foxglove.SceneUpdate"
    states = [json.loads(m) for m in got["/agent/3/state"]]
    assert all(len(s["p"]) == 3 and np.isfinite(s["formation_error_m"]) for s in states)
    assert "foxglove: ws://127.0.0.1" in out
    with open(run_dir / "run.mcap", "rb") as f:
        topics = {c.topic for c in mcap_reader.make_reader(f).get_summary().channels.values()}
    assert {f"/agent/{i}/pose" for i in range(1, 5)} <= topics and "/scene" in topics
    assert all((run_dir / f"vehicle_{i}.ulg").stat().st_size > 10_000 for i in range(1, 5))
    assert processes_mentioning(str(cfg)) == []
