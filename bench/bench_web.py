"""Issue 15 targets for the web view, with a real headless Chromium on the page (real processes on 127.0.0.1):

- page update rate during an N-agent flight (N = 32 if this machine flies 32, else the largest N that flies:
  every agent in OFFBOARD, loops at >= 90 % of their nominal rate);
- extra CPU of the web server with one page open and the 4 agents of square4 (target <= 3 % of a core);
- edit from the page to every agent's acknowledgement, p50 / p99 (target p99 <= 100 ms).

Prints figures (medians and percentiles); asserts nothing. Needs Debian's chromium.

    python bench/bench_web.py [--sizes 32,16,8] [--edits 30] [--cpu-window 10]
"""
from __future__ import annotations

import argparse
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.integration.browser import Browser, chromium_path  # noqa: E402
from tests.integration.conftest import free_port_block, scenario_copy  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")
SATURATED = 0.9  # agents below this fraction of their nominal loop rate: the machine cannot fly this many
ALL_FLYING = "SL.state.frame && SL.state.frame.flight_t !== null && SL.state.frame.agents.length === {n}" \
             " && SL.state.frame.agents.every(a => a.phase === 'flying')"


AGENTS_PER_PROCESS = [16]  # set from --agents-per-process


def ring_scenario(tmp: Path, n: int) -> Path:
    """square4's vehicles and gains, n agents on a circle 2 m apart, a directed ring pinned at agent 1."""
    def mutate(raw: dict) -> None:
        r = max(4.0, 2.0 * n / (2 * math.pi))
        raw["agents"] = [{"id": i + 1, "offset_m": [round(r * math.cos(2 * math.pi * i / n), 3),
                                                     round(r * math.sin(2 * math.pi * i / n), 3), 0.0]} for i in range(n)]
        raw["topology"] = {"W": [[1 if j == (i + 1) % n else 0 for j in range(n)] for i in range(n)],
                           "B": [1] + [0] * (n - 1)}
        for key in ("vehicle_base_port", "gcs_base_port", "gcs_link_base_port"):
            raw["mavlink"][key] = free_port_block(n)
        raw["sim"] = {"agents_per_process": min(n, AGENTS_PER_PROCESS[0])}  # hosted agents (gcs agent --ids)
    if n == 4:
        return scenario_copy(tmp)
    sub = tmp / f"n{n}"
    sub.mkdir()
    path = scenario_copy(sub, mutate=mutate)
    raw = yaml.safe_load(path.read_text())
    assert len(raw["agents"]) == n
    return path


def cpu_s(pid: int) -> float:
    stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(stat[11]) + int(stat[12])) / TICK


def group_cpu_s(pgid: int) -> float:
    """CPU seconds of every process in a process group (the browser and its helpers)."""
    total = 0.0
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(stat[2]) == pgid:
                total += (int(stat[11]) + int(stat[12])) / TICK
    return total


def child_pid(parent: int, marker: str) -> int:
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if ppid == parent and marker in cmd:
                return int(d.name)
    raise RuntimeError(f"no child {marker!r} of {parent}")


class Flight:
    """`gcs up --web` on a scenario; the page opened in Chromium."""

    def __init__(self, cfg: Path, run_dir: Path, duration: float, start_timeout: float = 30.0) -> None:
        self.port = free_port_block(1, socket.SOCK_STREAM)
        self.url = f"http://127.0.0.1:{self.port}/"
        self.up = subprocess.Popen([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(duration),
                                    "--run-dir", str(run_dir), "--web", f"127.0.0.1:{self.port}"], cwd=ROOT,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + start_timeout
        while True:
            try:
                self.web = child_pid(self.up.pid, "-m gcs web")
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.5):
                    break
            except (RuntimeError, OSError):
                if time.monotonic() > deadline or self.up.poll() is not None:
                    self.stop()
                    raise RuntimeError("the web view did not start")
                time.sleep(0.2)

    def stop(self) -> None:
        if self.up.poll() is None:
            self.up.send_signal(signal.SIGINT)
            try:
                self.up.wait(timeout=90)
            except subprocess.TimeoutExpired:
                os.killpg(self.up.pid, signal.SIGKILL)
                self.up.wait()


def page_rate(b: Browser, n: int, window: float) -> tuple[float, float]:
    """(frames per second the page drew, new samples per second per agent) over `window` seconds."""
    f0, u0, t0 = b.evaluate("SL.state.frames"), b.evaluate("Object.values(SL.state.updates).reduce((a, b) => a + b, 0)"), time.monotonic()
    time.sleep(window)
    f1, u1, t1 = b.evaluate("SL.state.frames"), b.evaluate("Object.values(SL.state.updates).reduce((a, b) => a + b, 0)"), time.monotonic()
    return (f1 - f0) / (t1 - t0), (u1 - u0) / (t1 - t0) / n


def bench_size(tmp: Path, n: int, window: float) -> bool:
    cfg = ring_scenario(tmp, n)
    try:
        flight = Flight(cfg, tmp / f"run-n{n}", duration=window + 40, start_timeout=90.0)
    except RuntimeError as exc:
        print(f"  N = {n:2d}: did NOT fly: {exc} within 90 s (load average {os.getloadavg()[0]:.0f})")
        return False
    try:
        with Browser(flight.url) as b:
            b.wait_for("SL.state.frames > 5", 60)
            try:
                b.wait_for(ALL_FLYING.format(n=n), 60)
                flew = True
            except RuntimeError:
                flew = False
            c0, t0 = group_cpu_s(b.proc.pid), time.monotonic()
            fps, per_agent = page_rate(b, n, window)
            browser = 100 * (group_cpu_s(b.proc.pid) - c0) / (time.monotonic() - t0)
            seen = b.evaluate("SL.state.frame.agents.length")
            flying = b.evaluate("SL.state.frame.agents.filter(a => a.phase === 'flying').length")
            hz = b.evaluate("SL.state.frame.agents.map(a => a.hz)")
    except RuntimeError as exc:  # the machine is saturated: the page did not even load
        print(f"  N = {n:2d}: did NOT fly, and the page could not be measured ({str(exc)[:120]}); "
              f"load average {os.getloadavg()[0]:.0f}")
        return False
    finally:
        flight.stop()
    loop_hz = float(np.median(hz)) if hz else float("nan")
    nominal = float(yaml.safe_load(cfg.read_text())["control"]["rate_hz"])
    keeps_up = flew and loop_hz >= SATURATED * nominal
    state = ("flew" if keeps_up else "reached the synchronised start, but the machine is saturated") if flew \
        else f"did NOT fly ({flying}/{n} agents flying, {seen} reporting)"
    print(f"  N = {n:2d}: {state}; page drew {fps:.1f} frames/s (target >= 10), each agent's status refreshed "
          f"{per_agent:.1f} times/s on the page; agent loop rates median {loop_hz:.1f} Hz (nominal {nominal:.0f}); "
          f"the browser itself used {browser:.0f} % of a core")
    return keeps_up


def bench_cpu_and_edits(tmp: Path, window: float, edits: int) -> None:
    cfg = ring_scenario(tmp, 4)
    flight = Flight(cfg, tmp / "run-n4", duration=8 + 2 * window + 0.6 * edits + 20)
    try:
        with Browser("about:blank") as b:
            b.evaluate("1")
            time.sleep(8)  # the swarm takes off; no page yet
            c0, t0 = cpu_s(flight.web), time.monotonic()
            time.sleep(window)
            idle = 100 * (cpu_s(flight.web) - c0) / (time.monotonic() - t0)
            b.navigate(flight.url)
            b.wait_for(ALL_FLYING.format(n=4), 40)
            time.sleep(1.0)
            c0, t0, g0 = cpu_s(flight.web), time.monotonic(), group_cpu_s(b.proc.pid)
            fps, _ = page_rate(b, 4, window)
            one = 100 * (cpu_s(flight.web) - c0) / (time.monotonic() - t0)
            browser = 100 * (group_cpu_s(b.proc.pid) - g0) / (time.monotonic() - t0)
            server, page = [], []
            for k in range(edits):
                target = 3 if k % 2 == 0 else 1
                r = b.evaluate(EDIT_JS % target)
                if not r or not r.get("ok"):
                    print(f"  edit {k}: {r}")
                    continue
                server.append(r["server_ms"])
                page.append(r["page_ms"])
                time.sleep(0.3)
    finally:
        flight.stop()
    print(f"  web server CPU, 4 agents flying: {idle:.2f} % of a core with no page, {one:.2f} % with one page "
          f"at {fps:.1f} frames/s (target <= 3 %); the browser drawing it: {browser:.0f} % of a core")
    if server:
        s, p = np.array(server), np.array(page)
        print(f"  edit from the page -> every agent's acknowledgement ({len(s)} leader-link moves): "
              f"p50 {np.percentile(s, 50):.1f} ms, p99 {np.percentile(s, 99):.1f} ms, max {s.max():.1f} ms (target p99 <= 100 ms)")
        print(f"  ... until the page shows all acknowledgements: p50 {np.percentile(p, 50):.1f} ms, "
              f"p99 {np.percentile(p, 99):.1f} ms")


# An edit as the Move button sends it; then wait on the page until it shows every acknowledgement.
EDIT_JS = """(async () => {
  const t0 = performance.now();
  const r = await SL.controls.edit({edit: {leader: [%d]}});
  if (!r.ok) return {ok: false, error: r.error};
  while (performance.now() - t0 < 5000) {
    const a = SL.state.acks;
    if (a && a.last_edit && a.last_edit.version === r.version && a.last_edit.to_all_acks_ms !== null)
      return {ok: true, server_ms: a.last_edit.to_all_acks_ms, page_ms: performance.now() - t0};
    await new Promise(res => setTimeout(res, 2));
  }
  return {ok: false, error: "no acknowledgement within 5 s"};
})()"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="32,16,8", help="swarm sizes to try for the page rate, largest first")
    ap.add_argument("--edits", type=int, default=30)
    ap.add_argument("--cpu-window", type=float, default=10.0)
    ap.add_argument("--agents-per-process", type=int, default=16, help="sim.agents_per_process of the N-agent runs")
    args = ap.parse_args()
    AGENTS_PER_PROCESS[0] = args.agents_per_process
    if chromium_path() is None:
        print("bench_web needs Debian's chromium (apt-get install -y chromium)")
        return
    with tempfile.TemporaryDirectory() as tmp:
        if args.edits > 0:
            print("[4 agents: web server CPU, edits from the page]")
            bench_cpu_and_edits(Path(tmp), args.cpu_window, args.edits)
        print("[page update rate during a flight, largest N first]")
        for n in (int(x) for x in args.sizes.split(",") if x):
            if bench_size(Path(tmp), n, args.cpu_window):
                break


if __name__ == "__main__":
    main()
