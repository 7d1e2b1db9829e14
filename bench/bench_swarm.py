"""Issue 3 targets for `gcs up configs/square4.yaml`: settle time, steady error, loop period, and the
state-to-setpoint latency, over a few real runs (real processes, UDP and Zenoh on 127.0.0.1).

Prints medians over runs; asserts nothing. State-to-setpoint latency = the age of the vehicle state a
setpoint was computed from when it was sent (LOCAL_POSITION_NED receipt -> SET_ATTITUDE_TARGET out),
plus the one-way loopback UDP time measured separately.

    python bench/bench_swarm.py [--runs 3] [--duration 20]
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from procs import cpu_by_role  # bench/procs.py

ROOT = Path(__file__).resolve().parents[1]


def udp_one_way_us(n: int = 2000) -> float:
    a, b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind(("127.0.0.1", 0))
    samples = []
    for _ in range(n):
        t = time.perf_counter_ns()
        a.sendto(b"x" * 60, b.getsockname())
        b.recvfrom(100)
        samples.append((time.perf_counter_ns() - t) / 1000.0)
    a.close()
    b.close()
    return statistics.median(samples)


def one_run(duration: float, run_dir: Path) -> dict:
    p = subprocess.Popen([sys.executable, "-m", "gcs", "up", "configs/square4.yaml", "--duration", str(duration),
                          "--run-dir", str(run_dir)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(3.0)
    cpu_a, t_a = cpu_by_role(p.pid), time.monotonic()
    time.sleep(max(1.0, duration - 2.0))
    cpu_b, t_b = cpu_by_role(p.pid), time.monotonic()
    p.wait()
    counts = {"vehicle": 4, "agent": 4, "leader": 1}
    cpu = {role: 100.0 * (cpu_b.get(role, 0) - cpu_a.get(role, 0)) / (t_b - t_a) / counts[role] for role in counts}
    summary = json.loads((run_dir / "summary.json").read_text())
    summary["cpu_percent_per_process"] = cpu
    return summary


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--duration", type=float, default=20.0)
    args = ap.parse_args()
    print(f"loopback UDP one-way (median): {udp_one_way_us():.0f} us")
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            s = one_run(args.duration, Path(tmp) / f"run{k}")
            runs.append(s)
            print(f"run {k + 1}: passed={s['passed']} load={os.getloadavg()[0]:.2f}")
    def med(key: str, agg=max) -> float:
        """Median over runs of the worst agent; a missing figure (never settled) counts as infinite."""
        return statistics.median(agg(float("inf") if a.get(key) is None else a[key] for a in s["agents"]) for s in runs)
    print(f"\nmedians over {len(runs)} runs of {args.duration:.0f} s (worst agent per run):")
    print(f"  settle to 0.1 m after OFFBOARD engaged:  {med('settle_time_0p1_s'):.2f} s   (target <= 2.5 s)")
    print(f"  settle to 0.05 m:                        {med('settle_time_0p05_s'):.2f} s")
    print(f"  steady formation error max:              {100 * med('steady_max_m'):.1f} cm  (target <= 5 cm)")
    print(f"  steady formation error rms:              {100 * med('steady_rms_m'):.1f} cm")
    print(f"  observer error rms:                      {100 * med('observer_rms_m'):.1f} cm")
    print(f"  position loop rate:                      {med('loop_hz', min):.1f} Hz  (target 100 Hz)")
    print(f"  position loop period p99:                {med('loop_period_p99_ms'):.2f} ms (target <= 12 ms)")
    print(f"  state-to-setpoint latency p99:           {med('state_age_p99_ms'):.2f} ms (target < 5 ms, + UDP one-way)")
    for role in ("vehicle", "agent", "leader"):
        vals = [s["cpu_percent_per_process"][role] for s in runs]
        print(f"  CPU per {role:7s} process (steady):       {statistics.median(vals):.1f} % of one core")


if __name__ == "__main__":
    main()
