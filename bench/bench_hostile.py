"""Issue 13: how long can one hostile Zenoh sample stall a control tick? A 100 Hz loop (sleeping to each
deadline, as the agent's) reads a neighbour's estimate through the agent's own `Latest` channel (decoded,
size-checked and range-checked in Zenoh's callback thread) while another process, over real Zenoh, puts on
that key: valid estimates, then single samples of 1, 10 and 40 MiB, a NaN time, a 1e308 position and garbage.
Prints, per kind, how late the loop's ticks were (p50 / p99 / worst) and what the channel kept; asserts nothing.

    python bench/bench_hostile.py [--seconds 6]
"""
from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.bus.bounds import Bounds  # noqa: E402
from gcs.bus.latest import Latest  # noqa: E402
from gcs.bus.session import SessionSpec, open_session  # noqa: E402

KEY = "bench/hostile/agent/2/estimate"
PERIOD_S = 0.01
MIB = 1 << 20
MAX_MESSAGE = [0]  # --max-message-bytes: Zenoh's own receive limit (0: Zenoh's default)

PUBLISHER = r'''
import struct, sys, time
import numpy as np
sys.path.insert(0, sys.argv[2])
from gcs.bus.messages import Estimate
from gcs.bus.session import SessionSpec, open_session
kind, port, seconds = sys.argv[1], sys.argv[3], float(sys.argv[4])
valid = Estimate(1, time.time(), np.array([4.0, 1.0, 3.0]), np.zeros(3), np.array([4.0, 0.0, 0.0])).encode()
payloads = {"valid": valid, "1MiB": b"\0" * (1 << 20), "10MiB": b"\0" * (10 << 20), "40MiB": b"\0" * (40 << 20),
            "nan": valid[:8] + struct.pack("<d", float("nan")) + valid[16:],
            "1e308": valid[:16] + struct.pack("<d", 1e308) + valid[24:], "garbage": bytes(range(256)) * 3}
with open_session(SessionSpec(listen=(), connect=(f"tcp/127.0.0.1:{port}",))) as s:
    pub = s.declare_publisher("bench/hostile/agent/2/estimate")
    time.sleep(0.5)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pub.put(payloads[kind] if kind != "valid" else Estimate(1, time.time(), np.array([4.0, 1.0, 3.0]), np.zeros(3),
                                                                  np.array([4.0, 0.0, 0.0])).encode())
        time.sleep(0.25 if kind.endswith("MiB") else 0.01)
'''


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def measure(kind: str, seconds: float) -> tuple[np.ndarray, int, int]:
    port = free_tcp_port()
    extra = (("transport/link/rx/max_message_size", MAX_MESSAGE[0]),) if MAX_MESSAGE[0] else ()
    with open_session(SessionSpec(listen=(f"tcp/127.0.0.1:{port}",), connect=(), extra=extra)) as session:
        bounds = Bounds(np.array([-100.0, -100.0, -10.0]), np.array([100.0, 100.0, 100.0]), 30.0)
        latest = Latest(session, KEY, bounds.estimate, 256, direct=True)  # decoded and range-checked as the agent does
        pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, kind, str(ROOT), str(port), str(seconds)])
        late: list[float] = []
        try:
            time.sleep(0.7)
            next_t = time.monotonic()
            end = next_t + seconds - 0.5
            while next_t < end:
                next_t += PERIOD_S
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                late.append(time.monotonic() - next_t)
                latest.latest()  # what the tick reads: a slot, never a decode
        finally:
            pub.wait()
            latest.close()
        return np.array(late) * 1e3, latest.count, latest.dropped


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--max-message-bytes", type=int, default=0, help="transport/link/rx/max_message_size")
    args = ap.parse_args()
    MAX_MESSAGE[0] = args.max_message_bytes
    print(f"a 100 Hz loop reading one Latest channel while another process puts on it (real Zenoh, {args.seconds:g} s each)")
    print(f"{'samples':>8} {'late p50 ms':>12} {'late p99 ms':>12} {'worst ms':>9} {'kept':>6} {'dropped':>8}")
    for kind in ("valid", "1MiB", "10MiB", "40MiB", "nan", "1e308", "garbage"):
        late, kept, dropped = measure(kind, args.seconds)
        print(f"{kind:>8} {np.percentile(late, 50):12.3f} {np.percentile(late, 99):12.3f} {late.max():9.3f} "
              f"{kept:6d} {dropped:8d}", flush=True)


if __name__ == "__main__":
    main()
