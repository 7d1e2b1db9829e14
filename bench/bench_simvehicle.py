"""Benchmark one simvehicle process: CPU % of one core, achieved physics rate and timing jitter at the
defaults (1 kHz physics, 500 Hz attitude, 50 Hz position telemetry), and the largest physics rate it sustains.

    python bench/bench_simvehicle.py [--seconds 10] [--no-sweep]

Each measurement is a real `python -m simvehicle` subprocess on free ports. CPU is read from
/proc/<pid>/stat over a window that starts after the process is up (imports excluded). The loop's own
figures come from the statistics line the vehicle logs on exit. Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gcs.mavlink.codec import MavCodec  # noqa: E402
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER, Px4Mode, mavlink2  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "square4.yaml"
CLK_TCK = os.sysconf("SC_CLK_TCK")
STATS_RE = re.compile(
    r"physics (?P<rate>[\d.]+) Hz .*resyncs (?P<resyncs>\d+), step lateness p50 (?P<lat50>[\d.]+) ms "
    r"p99 (?P<lat99>[\d.]+) ms max (?P<latmax>[\d.]+) ms, wake late p50 (?P<wake50>[\d.]+) ms "
    r"p99 (?P<wake99>[\d.]+) ms, cpu (?P<cpu>[\d.]+) %"
)


def _free_base() -> int:
    for base in range(24000 + (os.getpid() % 500) * 16, 60000, 16):
        try:
            for port in (base, base + 8):
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    s.bind(("127.0.0.1", port))
            return base
        except OSError:
            continue
    raise RuntimeError("no free UDP ports")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime + stime


class Client:
    """The ground side of one vehicle, as the gcs agent drives it (heartbeat, setpoints, arm, OFFBOARD)."""

    def __init__(self, vehicle_port: int, gcs_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", gcs_port))
        self.sock.setblocking(False)
        self.dest = ("127.0.0.1", vehicle_port)
        self.codec = MavCodec(GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER)
        self.mav = self.codec.mav
        self.heard = False
        self.up_m, self.vup_mps = 0.0, 0.0

    def send(self, msg) -> None:
        self.sock.sendto(self.codec.encode(msg), self.dest)

    def drain(self) -> None:
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            for m in self.codec.decode(data).messages:
                self.heard |= m.get_type() == "HEARTBEAT"
                if m.get_type() == "LOCAL_POSITION_NED":
                    self.up_m, self.vup_mps = -m.z, -m.vz

    def hover_thrust(self, hover: float = 0.5, height_m: float = 2.0) -> float:
        """Hover thrust plus a PD on height, like the closed-loop test's client."""
        return min(1.0, max(0.0, hover * (1.0 + 0.4 * (height_m - self.up_m) - 0.5 * self.vup_mps)))

    def setpoint(self, thrust: float) -> None:
        self.send(self.mav.set_attitude_target_encode(0, 1, 1, ATTITUDE_THRUST_TYPE_MASK, [1, 0, 0, 0], 0, 0, 0, thrust))

    def command(self, cmd: int, *p: float) -> None:
        p = tuple(p) + (0.0,) * (7 - len(p))
        self.send(self.mav.command_long_encode(1, 1, cmd, 0, *p))


def measure(seconds: float, fly: bool, overrides: tuple[str, ...] = ()) -> dict[str, float]:
    base = _free_base()
    args = [sys.executable, "-m", "simvehicle", "--config", str(CONFIG), "--id", "1",
            "--set", f"mavlink.vehicle_base_port={base}", "--set", f"mavlink.gcs_base_port={base + 8}"]
    for o in overrides:
        args += ["--set", o]
    log = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen(args, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, text=True)
    client = Client(base, base + 8)
    try:
        deadline = time.monotonic() + 20
        while not client.heard and time.monotonic() < deadline:
            client.drain()
            time.sleep(0.01)
        if not client.heard:
            raise RuntimeError("vehicle did not start")
        if fly:  # the gcs start-up: 100 Hz position, setpoints, arm, OFFBOARD, then 100 Hz setpoints
            client.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10_000)
            for _ in range(50):
                client.setpoint(0.0)
                client.drain()
                time.sleep(0.01)
            client.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            main, sub = Px4Mode.OFFBOARD.value
            client.command(mavlink2.MAV_CMD_DO_SET_MODE, 129, main, sub)
        t_up = time.monotonic() + (3.0 if fly else 0.5)  # let it climb to 2 m before measuring
        while time.monotonic() < t_up:
            client.drain()
            if fly:
                client.setpoint(client.hover_thrust())
            time.sleep(0.01)
        height_at_start = client.up_m
        c0, t0 = _cpu_s(proc.pid), time.monotonic()
        next_sp = t0
        while time.monotonic() - t0 < seconds:
            client.drain()
            if fly and time.monotonic() >= next_sp:
                client.setpoint(client.hover_thrust())
                next_sp += 0.01
            time.sleep(0.005)
        cpu = 100.0 * (_cpu_s(proc.pid) - c0) / (time.monotonic() - t0)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        client.sock.close()
    log.seek(0)
    text = log.read()
    m = STATS_RE.search(text)
    if m is None:
        raise RuntimeError(f"no statistics line in the vehicle's output:\n{text}")
    out = {k: float(v) for k, v in m.groupdict().items()}
    out["cpu_proc"] = cpu
    out["height_m"] = height_at_start
    return out


def sustains(physics_hz: float, seconds: float) -> tuple[bool, dict[str, float]]:
    r = measure(seconds, fly=False, overrides=(f"vehicle.physics_hz={physics_hz}",
                                               f"vehicle.attitude_hz={physics_hz / 2}"))
    return r["rate"] >= 0.99 * physics_hz and r["resyncs"] == 0, r


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=10.0, help="measurement window per run")
    ap.add_argument("--no-sweep", action="store_true", help="skip the largest-sustained-rate sweep")
    args = ap.parse_args()
    print(f"simvehicle benchmark on {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    for label, fly in (("idle on the ground, no client", False), ("flying OFFBOARD at 2 m, 100 Hz setpoints and LOCAL_POSITION_NED", True)):
        r = measure(args.seconds, fly)
        print(f"\n[{label}] defaults: 1000 Hz physics, 500 Hz attitude, 50 Hz LOCAL_POSITION_NED")
        if fly:
            print(f"  height at start of window {r['height_m']:.2f} m")
        print(f"  CPU                 {r['cpu_proc']:6.2f} % of one core (/proc), loop's own count {r['cpu']:.2f} %")
        print(f"  physics rate        {r['rate']:8.1f} Hz, resyncs {r['resyncs']:.0f}")
        print(f"  step lateness       p50 {r['lat50']:.3f} ms  p99 {r['lat99']:.3f} ms  max {r['latmax']:.3f} ms"
              f"  (a step is computed up to one 5 ms wake after its deadline; never a variable dt)")
        print(f"  wake jitter         p50 {r['wake50']:.3f} ms  p99 {r['wake99']:.3f} ms  (woken late vs. the 5 ms grid)")
    if args.no_sweep:
        return 0
    print("\n[largest sustained physics rate] attitude at half the physics rate, idle; pass = >= 99 % of nominal, "
          "no resync")
    best, rate = 0.0, 1000.0
    while True:
        ok, r = sustains(rate, min(args.seconds, 5.0))
        print(f"  {rate:7.0f} Hz: achieved {r['rate']:8.1f} Hz, cpu {r['cpu_proc']:6.1f} %, resyncs {r['resyncs']:.0f}"
              f", load {os.getloadavg()[0]:.1f} -> {'ok' if ok else 'FAIL'}")
        if not ok:
            break
        best, rate = rate, rate * 2
    lo, hi = best, rate
    while best and hi - lo > 0.1 * lo:
        mid = round((lo + hi) / 2, -2)
        ok, r = sustains(mid, min(args.seconds, 5.0))
        print(f"  {mid:7.0f} Hz: achieved {r['rate']:8.1f} Hz, cpu {r['cpu_proc']:6.1f} %, resyncs {r['resyncs']:.0f}"
              f", load {os.getloadavg()[0]:.1f} -> {'ok' if ok else 'FAIL'}")
        lo, hi = (mid, hi) if ok else (lo, mid)
    print(f"  largest sustained: {lo:.0f} Hz (a FAIL at well under 100 % CPU means the process was starved by "
          f"other load, not CPU-bound)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
