"""Flying over emulated links: `gcs up` with its UDP relay and delay compensation, `gcs sim` on the same
links model, and a blackout that ends in the vehicle's failsafe and an automatic re-engagement."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from datetime import datetime

import numpy as np
import pytest

from gcs.control.formation import formation_error
from gcs.scenario.records import read_table
from gcs.scenario import load_scenario

from .conftest import ROOT, processes_mentioning, scenario_copy

FLIGHT_S = 12.0
BLACKOUT_AT_S, BLACKOUT_FOR_S = 6.0, 2.0


def _up(tmp_path, launch, *sets: str, flight_s: float = FLIGHT_S):
    cfg = scenario_copy(tmp_path)
    run_dir = tmp_path / "run"
    args = ["up", str(cfg), "--duration", str(flight_s), "--run-dir", str(run_dir)]
    for s in sets:
        args += ["--set", s]
    p = launch(*args, marker=str(cfg))
    out, err = p.communicate(timeout=120)
    assert processes_mentioning(str(cfg)) == [], "a child outlived gcs up"
    return cfg, run_dir, p.returncode, out, err


def _sim(cfg, tmp_path, *sets: str) -> dict:
    sim_dir = tmp_path / "sim"
    args = [sys.executable, "-m", "gcs", "sim", str(cfg), "--duration", str(FLIGHT_S), "--run-dir", str(sim_dir)]
    for s in sets:
        args += ["--set", s]
    r = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode in (0, 1), r.stderr
    return {a["id"]: a for a in json.loads((sim_dir / "summary.json").read_text())["agents"]}


@pytest.mark.parametrize("delay_ms", [60])  # the harder of the two the project quotes; 30 ms: bench_links.py
def test_delayed_links_fly_and_gcs_sim_predicts_them(tmp_path, launch, delay_ms):
    """Each way delayed: the formation holds (the targets of docs/benchmarks.md) and gcs sim agrees with the real flight
    (settle within 0.5 s, steady max within 2 cm)."""
    link = f"links.mavlink.delay_ms={delay_ms}"
    cfg, run_dir, code, out, err = _up(tmp_path, launch, link)
    assert code == 0, out[-3000:] + err[-3000:]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["links"]["active"] and f"{delay_ms} ms" in " ".join(summary["links"]["summary"])
    assert f"emulated link: agent 1 MAVLink up: {delay_ms} ms" in out  # shown in the live table
    relay = json.loads((run_dir / "relay.json").read_text())
    assert relay["1"]["up"]["sent"] > 500 and relay["1"]["down"]["sent"] > 500
    up = {a["id"]: a for a in summary["agents"]}
    for a in up.values():
        assert a["rtt_p50_ms"] == pytest.approx(2 * delay_ms, abs=8)  # TIMESYNC sees the round trip
        assert a["state_age_p50_ms"] == pytest.approx(delay_ms, abs=8)  # from the vehicle's sample time
        assert a["steady_max_m"] < 0.05 and a["settle_time_0p1_s"] < 2.5
    sim = _sim(cfg, tmp_path, link)
    for i in up:
        assert abs(sim[i]["settle_time_0p1_s"] - up[i]["settle_time_0p1_s"]) < 0.5, (i, sim[i], up[i])
        assert abs(sim[i]["steady_max_m"] - up[i]["steady_max_m"]) < 0.02, (i, sim[i], up[i])


def _log_time(line: str) -> float:
    return datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()


def test_a_blackout_ends_in_hold_and_the_agent_re_engages_on_its_own(tmp_path, launch):
    blackout = f"links.agents.2.mavlink.blackouts=[{{at_s: {BLACKOUT_AT_S}, for_s: {BLACKOUT_FOR_S}}}]"
    cfg, run_dir, code, out, err = _up(tmp_path, launch, blackout, flight_s=14.0)
    summary = json.loads((run_dir / "summary.json").read_text())
    t0 = summary["t0_wall"]
    by_id = {a["id"]: a for a in summary["agents"]}
    assert all(by_id[i]["failure"] is None for i in (1, 3, 4)) and by_id[2]["failure"] is None
    # the vehicle's own failsafe (COM_OF_LOSS_T = 1 s): HOLD within 1.3 s of the link going silent
    vlog = (run_dir / "logs" / "vehicle-2.log").read_text().splitlines()
    [loss] = [line for line in vlog if "Offboard loss, failsafe: HOLD" in line]
    assert 0.9 <= _log_time(loss) - (t0 + BLACKOUT_AT_S) <= 1.3
    [outage] = by_id[2]["outages"]  # recorded, in seconds since the start
    assert BLACKOUT_AT_S < outage["start"] < BLACKOUT_AT_S + 0.7
    assert outage["link_back"] == pytest.approx(BLACKOUT_AT_S + BLACKOUT_FOR_S, abs=0.2)
    assert outage["vehicle_hold"] is not None and outage["resumed"] > outage["link_back"]
    alog = (run_dir / "logs" / "agent-2.log").read_text()
    assert re.search(r"re-engaged [0-9.]+ s after the outage began", alog)
    # back within 0.1 m of its slot 3 s after the link returned, and stays there
    sc = load_scenario(cfg)
    d = read_table(run_dir / "agent_2.csv")
    t = d.t_state - t0
    p0 = np.array([sc.leader.trajectory.sample(x)[0] for x in t])
    err_m = formation_error(d.p, np.array(sc.agent(2).offset_m), p0)
    late = (t >= BLACKOUT_AT_S + BLACKOUT_FOR_S + 3.0) & d.engaged
    assert late.sum() > 100 and err_m[late].max() < 0.1, err_m[late].max()
    # it did drift: the first samples after the link is back show the vehicle held while the leader moved on
    # (no sample arrives during the blackout itself)
    after = (t > outage["link_back"]) & (t < outage["link_back"] + 0.5)
    assert after.sum() > 5 and err_m[after].max() > 0.1, err_m[after]
