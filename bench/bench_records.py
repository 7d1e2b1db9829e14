"""Issue 28's costs, measured side by side in one run (medians of --repeat runs):

- the flight log (ULog) a vehicle writes: CPU per vehicle in real time, a simvehicle flying in-process on a fake
  clock with and without its log (target with run.mcap: <= 0.3 % of a core per agent);
- run.mcap, written after the flight: seconds for `gcs sim` runs of 4 and 32 agents;
- the live Foxglove server of `gcs up --foxglove`: its CPU with no client and with one client subscribed to
  every channel, at 4 and 32 agents (real processes on 127.0.0.1).

Prints figures; asserts nothing.

    python bench/bench_records.py [--repeat 3] [--sizes 4,32] [--window 8]
"""
from __future__ import annotations

import argparse
import asyncio
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.bench_web import child_pid, cpu_s, ring_scenario  # noqa: E402
from gcs.mavlink.memory import MemoryTransport  # noqa: E402
from gcs.mavlink.px4 import mavlink2  # noqa: E402
from gcs.mavlink.codec import MavCodec  # noqa: E402
from gcs.report.mcap_export import write_run_mcap  # noqa: E402
from gcs.scenario import load_scenario  # noqa: E402
from gcs.sim.run import run_sim  # noqa: E402
from simvehicle.host import VehicleHost  # noqa: E402
from tests.integration.conftest import free_port_block  # noqa: E402
from tests.integration.foxglove_client import _collect  # noqa: E402

CONFIG = ROOT / "configs" / "square4.yaml"
WAKE_S = 0.005


def vehicle_cpu_s(flight_s: float, log_dir: Path | None) -> tuple[float, float]:
    """CPU seconds one vehicle takes to fly `flight_s` of fake time (armed, taking off), in-process, and the
    seconds of it spent on its flight log (timed around the one call that feeds it)."""
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    host = VehicleHost(sc, (1,), now=0.0, transports=lambda _ep: MemoryTransport(), wall=1.7e9,
                       flight_log_dir=log_dir)
    v = host.vehicles[0]
    codec = MavCodec(255, 190)
    t = 0.0
    host.tick(t)
    v.server.transport.deliver(codec.encode(codec.mav.command_long_encode(
        1, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)))
    v.server.transport.deliver(codec.encode(codec.mav.command_long_encode(
        1, 1, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0)))
    logging_s = [0.0]
    feed = v._log_flight  # noqa: SLF001 (the bench times the vehicle's own call)

    def timed(now: float, texts: tuple) -> None:
        t0 = time.perf_counter()
        feed(now, texts)
        logging_s[0] += time.perf_counter() - t0

    v._log_flight = timed  # type: ignore[method-assign]
    c0 = time.process_time()
    for _ in range(int(flight_s / WAKE_S)):
        t += WAKE_S
        host.tick(t)
        v.server.transport.take_sent()
    took = time.process_time() - c0
    host.close()
    return took, logging_s[0]


def bench_flight_log(repeat: int, flight_s: float) -> None:
    total, logging = [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            cpu, log_s = vehicle_cpu_s(flight_s, Path(d))
            total.append(cpu)
            logging.append(log_s)
    share = [100 * x / flight_s for x in logging]
    print(f"  flight log: a vehicle in real time takes {100 * np.median(total) / flight_s:.2f} % of a core, of which "
          f"its ULog {np.median(share):.3f} % ({min(share):.3f}-{max(share):.3f}, {repeat} runs of {flight_s:.0f} s; "
          f"{100 * np.median(logging) / np.median(total):.1f} % of the vehicle's CPU)")


def bench_mcap(repeat: int, sizes: list[int], duration_s: float) -> None:
    for n in sizes:
        took = []
        with tempfile.TemporaryDirectory() as d:
            cfg = ring_scenario(Path(d), n)
            sc = load_scenario(cfg)
            run = Path(d) / "run"
            run_sim(sc, duration_s, run, str(cfg))
            for _ in range(repeat):
                t0 = time.perf_counter()
                write_run_mcap(run)
                took.append(time.perf_counter() - t0)
            size = (run / "run.mcap").stat().st_size
        print(f"  run.mcap of a {duration_s:.0f} s gcs sim run of {n} agents: {np.median(took):.2f} s "
              f"({min(took):.2f}-{max(took):.2f}), {size / 1e6:.1f} MB")


def _watch(url: str, window: float, topics: list[str]) -> int:
    async def run() -> int:
        try:
            await asyncio.wait_for(_collect(url, topics, 10 ** 9), window)
        except asyncio.TimeoutError:
            pass
        return 0
    return asyncio.run(run())


def bench_live(sizes: list[int], window: float) -> None:
    for n in sizes:
        with tempfile.TemporaryDirectory() as d:
            cfg = ring_scenario(Path(d), n)
            port = free_port_block(1, socket.SOCK_STREAM)
            up = subprocess.Popen([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(3 * window + 30),
                                   "--run-dir", str(Path(d) / "run"), "--foxglove", f"127.0.0.1:{port}"], cwd=ROOT,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
            try:
                deadline = time.monotonic() + 90
                while True:
                    try:
                        fox = child_pid(up.pid, "-m gcs foxglove")
                        with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                            break
                    except (RuntimeError, OSError):
                        if time.monotonic() > deadline or up.poll() is not None:
                            raise RuntimeError(f"N = {n}: the Foxglove server did not start") from None
                        time.sleep(0.2)
                time.sleep(10 if n <= 8 else 20)  # the swarm takes off
                if not Path(f"/proc/{fox}").exists():
                    log = Path(d) / "run" / "logs" / "foxglove.log"
                    raise RuntimeError(f"N = {n}: the Foxglove server exited: "
                                       f"{log.read_text()[-600:] if log.exists() else 'no log'}")
                c0, t0 = cpu_s(fox), time.monotonic()
                time.sleep(window)
                idle = 100 * (cpu_s(fox) - c0) / (time.monotonic() - t0)
                topics = [f"/agent/{i}/{k}" for i in range(1, n + 1) for k in ("pose", "estimate", "state")]
                c0, t0 = cpu_s(fox), time.monotonic()
                _watch(f"ws://127.0.0.1:{port}", window, topics + ["/leader", "/scene", "/topology"])
                one = 100 * (cpu_s(fox) - c0) / (time.monotonic() - t0)
            finally:
                if up.poll() is None:
                    up.send_signal(signal.SIGINT)
                    try:
                        up.wait(timeout=90)
                    except subprocess.TimeoutExpired:
                        os.killpg(up.pid, signal.SIGKILL)
                        up.wait()
        print(f"  live Foxglove server, {n} agents flying: {idle:.2f} % of a core with no client, {one:.2f} % with "
              f"one client subscribed to every channel ({one / n:.3f} % per agent)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", default="4,32")
    ap.add_argument("--window", type=float, default=8.0, help="seconds each live CPU figure is measured over")
    ap.add_argument("--flight", type=float, default=20.0, help="fake seconds of the in-process vehicle flight")
    ap.add_argument("--skip-live", action="store_true")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"machine: {os.cpu_count()} cores; load average {os.getloadavg()[0]:.2f}")
    bench_flight_log(args.repeat, args.flight)
    bench_mcap(args.repeat, sizes, 10.0)
    if not args.skip_live:
        bench_live(sizes, args.window)


if __name__ == "__main__":
    main()
