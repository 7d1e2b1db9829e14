"""A host's agents hear one estimate on one Zenoh session: the cost of a put delivered to its co-hosted
subscribers (decoded, bounds-checked, into each one's slot), with one decode per subscriber and with one for
them all (`SharedDecoding`), side by side in one run. Real Zenoh session, real decoders. Prints medians.

    python bench/bench_shared_decode.py [--subscribers 2] [--samples 20000] [--repeats 5]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gcs.bus.bounds import Bounds
from gcs.bus.latest import Latest, SharedDecoding
from gcs.bus.messages import Estimate
from gcs.bus.session import SessionSpec, open_session


def per_put_us(session, key: str, decode, subscribers: int, samples: int) -> float:
    subs = [Latest(session, key, decode, 256, direct=True) for _ in range(subscribers)]
    pub = session.declare_publisher(key)
    payloads = [Estimate(i, time.time(), np.full(3, 1.0), np.zeros(3), np.zeros(3)).encode() for i in range(samples)]
    t0 = time.perf_counter()
    for p in payloads:  # a new sample every put, as in flight
        pub.put(p)
    dt = time.perf_counter() - t0
    assert all(s.count == samples for s in subs), "a subscriber missed samples"
    for s in subs:
        s.close()
    pub.undeclare()
    return dt / samples * 1e6


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--subscribers", type=int, default=2, help="co-hosted subscribers of the key (a ring: 2)")
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    bounds = Bounds(np.full(3, -100.0), np.full(3, 100.0), 30.0)
    own, shared = [], []
    with open_session(SessionSpec(listen=("tcp/127.0.0.1:0",))) as session:
        for r in range(args.repeats):
            own.append(per_put_us(session, f"bench/own/{r}", bounds.estimate, args.subscribers, args.samples))
            table = SharedDecoding()
            key = f"bench/shared/{r}"
            shared.append(per_put_us(session, key, table.of(key, bounds.estimate), args.subscribers, args.samples))
    a, b = statistics.median(own), statistics.median(shared)
    print(f"one estimate put to {args.subscribers} co-hosted subscribers, median of {args.repeats} x {args.samples}:")
    print(f"  a decode per subscriber: {a:6.2f} us")
    print(f"  one decode for all:      {b:6.2f} us   ({a / b:.2f}x, {a - b:.2f} us less per sample)")


if __name__ == "__main__":
    main()
