"""One swarm over three network stacks, as over three machines: the vehicles on one, a Zenoh router with the leader
and agents 1-2 on the second, a second router with agents 3-4 on the third. The parts start 12 s apart, the
third machine is cut off for 2 s in flight, and the swarm recovers. Needs root and `ip netns` (Linux network
namespaces joined by a bridge); skipped, with the reason, elsewhere."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.scenario.records import read_table

from .conftest import ROOT, scenario_copy, wait_for

pytestmark = pytest.mark.integration

CUT_AT_S = 4.0  # into the flight
CUT_S = 2.0
FLIGHT_S = 14.0
ROUTER_PORT = 7447


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True)


def _why_no_netns() -> str | None:
    if sys.platform != "linux" or shutil.which("ip") is None:
        return "needs Linux and iproute2's `ip`"
    if os.geteuid() != 0:
        return "needs root to create network namespaces"
    probe = f"slprobe{os.getpid()}"
    if _ip("netns", "add", probe).returncode != 0:
        return "`ip netns add` is refused here"
    _ip("netns", "del", probe)
    return None


class Lab:
    """Three namespaces on one bridge: V (vehicles) .1, A .2, B .3 on 10.231.<n>.0/24."""

    def __init__(self) -> None:
        n = os.getpid() % 250
        self.net = f"10.231.{n}"
        self.bridge = f"slbr{n}"
        self.names = {k: f"sl{k}{n}" for k in "vab"}
        self.veth = {k: f"slv{k}{n}" for k in "vab"}
        self.procs: list[subprocess.Popen] = []

    def addr(self, k: str) -> str:
        return f"{self.net}.{'vab'.index(k) + 1}"

    def up(self) -> None:
        steps = [("link", "add", self.bridge, "type", "bridge"), ("link", "set", self.bridge, "up")]
        for k, ns in self.names.items():
            peer = f"{self.veth[k]}p"
            steps += [("netns", "add", ns), ("link", "add", self.veth[k], "type", "veth", "peer", "name", peer),
                      ("link", "set", peer, "netns", ns), ("link", "set", self.veth[k], "master", self.bridge),
                      ("link", "set", self.veth[k], "up"), ("-n", ns, "link", "set", "lo", "up"),
                      ("-n", ns, "addr", "add", f"{self.addr(k)}/24", "dev", peer),
                      ("-n", ns, "link", "set", peer, "up")]
        for step in steps:
            r = _ip(*step)
            assert r.returncode == 0, f"ip {' '.join(step)}: {r.stderr}"

    def run(self, k: str, module: str, *args: str, log: Path) -> subprocess.Popen:
        with open(log, "w") as f:
            p = subprocess.Popen(["ip", "netns", "exec", self.names[k], sys.executable, "-m", module, *args],
                                 cwd=ROOT, stdout=f, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        self.procs.append(p)
        return p

    def cut(self, k: str, down: bool) -> None:
        assert _ip("link", "set", self.veth[k], "down" if down else "up").returncode == 0

    def down(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for ns in self.names.values():
            _ip("netns", "del", ns)
        _ip("link", "del", self.bridge)


@pytest.fixture
def lab():
    why = _why_no_netns()
    if why:
        pytest.skip(why)
    lab = Lab()
    try:
        lab.up()
        yield lab
    finally:
        lab.down()


def _formation_error(cfg: Path, run: Path, agent: int, t0: float) -> tuple[np.ndarray, np.ndarray]:
    from gcs.control.formation import formation_error
    from gcs.scenario.loader import load_scenario
    sc = load_scenario(cfg)
    table = read_table(run / f"agent_{agent}.csv")
    t = table.t_state - t0
    f = np.array(sc.agent(agent).offset_m)
    err = np.array([formation_error(p, f, sc.leader.trajectory.sample(float(x))[0]) for p, x in zip(table.p, t)])
    return t, err


def _split_scenario(tmp_path: Path, lab: Lab) -> Path:
    v = lab.addr("v")

    def mutate(raw: dict) -> None:
        raw["sim"] = {"vehicles": "external"}
        base = raw["mavlink"]["vehicle_base_port"]
        for k, agent in enumerate(raw["agents"]):  # each agent dials its vehicle on the vehicles' machine
            agent["mavlink"] = {"connection": f"udpout:{v}:{base + k}"}
        raw["zenoh"] = {"mode": "client", "connect": [f"tcp/127.0.0.1:{ROUTER_PORT}"]}
        raw["duration_s"] = FLIGHT_S

    cfg = scenario_copy(tmp_path, mutate=mutate)
    lab.run("v", "simvehicle", "--config", str(cfg), "--ids", "1-4", "--listen", "0.0.0.0",
            log=tmp_path / "vehicles.log")
    lab.run("a", "gcs", "router", "--config", str(cfg), "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}",
            log=tmp_path / "router-a.log")
    lab.run("b", "gcs", "router", "--config", str(cfg), "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}", "--connect",
            f"tcp/{lab.addr('a')}:{ROUTER_PORT}", log=tmp_path / "router-b.log")
    time.sleep(1.0)
    return cfg


def _fly(tmp_path: Path, lab: Lab, cfg: Path, name: str, apart_s: float,
         duration_s: float = FLIGHT_S) -> tuple[subprocess.Popen, subprocess.Popen]:
    part_b = lab.run("b", "gcs", "up", str(cfg), "--only", "agents=3-4", "--run-dir", str(tmp_path / f"{name}-b"),
                     "--duration", str(duration_s), log=tmp_path / f"{name}-b.txt")
    time.sleep(apart_s)
    part_a = lab.run("a", "gcs", "up", str(cfg), "--only", "leader,agents=1-2", "--run-dir",
                     str(tmp_path / f"{name}-a"), "--duration", str(duration_s), log=tmp_path / f"{name}-a.txt")
    return part_a, part_b


def _merge(tmp_path: Path, name: str) -> dict:
    merged = tmp_path / f"{name}-merged"
    r = subprocess.run([sys.executable, "-m", "gcs", "report", str(tmp_path / f"{name}-a"), str(tmp_path / f"{name}-b"),
                        "-o", str(merged)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((merged / "summary.json").read_text())


def test_a_swarm_over_three_network_stacks_started_12_s_apart_passes_and_survives_a_2_s_cut(tmp_path, lab):
    cfg = _split_scenario(tmp_path, lab)
    # 1. the parts 12 s apart: the formation flies and passes, one merged report
    part_a, part_b = _fly(tmp_path, lab, cfg, "late", 12.0, duration_s=12.0)
    assert part_a.wait(90) == 0, (tmp_path / "late-a.txt").read_text()[-4000:]
    assert part_b.wait(60) == 0, (tmp_path / "late-b.txt").read_text()[-4000:]
    summary = _merge(tmp_path, "late")
    assert summary["passed"] and len(summary["agents"]) == 4, summary.get("failures")
    for agent in summary["agents"]:
        assert agent["settle_time_0p1_s"] <= 2.5 and agent["steady_max_m"] <= 0.05, agent

    # 2. machine B cut off for 2 s in flight: its rows go stale, the swarm recovers, nothing is lost
    part_a, part_b = _fly(tmp_path, lab, cfg, "cut", 0.0)
    assert wait_for(lambda: "synchronised start" in (tmp_path / "cut-a.txt").read_text(), 60), \
        (tmp_path / "cut-a.txt").read_text()[-3000:]
    time.sleep(CUT_AT_S)
    lab.cut("b", down=True)
    time.sleep(CUT_S)
    lab.cut("b", down=False)
    back_wall = time.time()
    assert part_a.wait(90) in (0, 1) and part_b.wait(60) in (0, 1)  # a cut flight is judged, not refused
    assert "STALE" in (tmp_path / "cut-a.txt").read_text()  # agents 3-4's rows while cut off
    summary = _merge(tmp_path, "cut")
    assert summary["complete"] and summary["stopped"] is None, summary["stopped"]  # it ran its course
    t0 = summary["t0_wall"]
    merged = tmp_path / "cut-merged"
    for i in (1, 2, 3, 4):  # every agent within 0.1 m again within 5 s of the link's return, and stays there
        t, err = _formation_error(cfg, merged, i, t0)
        assert t[-1] >= FLIGHT_S - 0.5, f"agent {i}: records end at {t[-1]:.1f} s"  # nothing lost
        after = (t >= back_wall - t0) & (t <= FLIGHT_S)
        late = t[after & (err > 0.1)]
        recovered_s = (late.max() - (back_wall - t0)) if late.size else 0.0
        assert recovered_s <= 5.0, f"agent {i}: {recovered_s:.2f} s to be back within 0.1 m"
    assert json.loads((merged / "agent_3.json").read_text())["outages"]  # agent 3 saw its link go and come back
