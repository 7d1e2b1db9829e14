"""Issue 5 figures: the cost of MAVLink 2 signing per message, and the latency a Zenoh router hop adds.

    python bench/bench_links.py
Prints medians; asserts nothing.
"""
from __future__ import annotations

import hashlib
import socket
import statistics
import subprocess
import sys
import threading
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.bus.session import SessionSpec, open_session  # noqa: E402
from gcs.mavlink.codec import MavCodec  # noqa: E402
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK  # noqa: E402
from gcs.mavlink.signing import ReplayGuard, Signing, signing_timestamp  # noqa: E402

KEY = hashlib.sha256(b"bench").digest()


def signing_cost() -> None:
    def setpoint(mav):
        return mav.set_attitude_target_encode(0, 1, 1, ATTITUDE_THRUST_TYPE_MASK, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)

    def signing(link_id: int) -> Signing:
        return Signing(KEY, link_id, ReplayGuard(timestamp=signing_timestamp(time.time())))

    plain, signed = MavCodec(245, 190), MavCodec(245, 190, signing=signing(1))
    rx_plain, rx_signed = MavCodec(1, 1), MavCodec(1, 1, signing=signing(2))
    n = 5000
    res = {}
    for name, codec in (("plain", plain), ("signed", signed)):
        res[f"pack {name}"] = statistics.median(timeit.repeat(lambda: codec.encode(setpoint(codec.mav)), number=n,
                                                              repeat=5)) / n
    frames_plain = [plain.encode(setpoint(plain.mav)) for _ in range(n)]
    frames_signed = [signed.encode(setpoint(signed.mav)) for _ in range(n)]
    t = time.perf_counter()
    for f in frames_plain:
        rx_plain.decode(f)
    res["parse plain"] = (time.perf_counter() - t) / n
    t = time.perf_counter()
    for f in frames_signed:
        assert rx_signed.decode(f).messages
    res["parse+verify signed"] = (time.perf_counter() - t) / n
    print("MAVLink 2 signing, SET_ATTITUDE_TARGET (pymavlink, median):")
    for k, v in res.items():
        print(f"  {k:22s} {v * 1e6:7.1f} us")
    print(f"  signing adds {1e6 * (res['pack signed'] - res['pack plain']):.1f} us to pack and "
          f"{1e6 * (res['parse+verify signed'] - res['parse plain']):.1f} us to parse; +13 bytes per frame "
          f"({len(frames_signed[0])} vs {len(frames_plain[0])})")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def one_way(pub_spec: SessionSpec, sub_spec: SessionSpec, n: int = 1000, rate_hz: float = 200.0) -> list[float]:
    lat: list[float] = []
    done = threading.Event()
    with open_session(sub_spec) as sub_s, open_session(pub_spec) as pub_s:
        def on(sample) -> None:
            lat.append((time.perf_counter_ns() - int(sample.payload.to_bytes())) / 1000.0)
            if len(lat) >= n:
                done.set()
        sub = sub_s.declare_subscriber("bench/hop", on)
        pub = pub_s.declare_publisher("bench/hop")
        time.sleep(0.5)
        next_t = time.perf_counter()
        for _ in range(n):
            pub.put(str(time.perf_counter_ns()).encode())
            next_t += 1.0 / rate_hz
            time.sleep(max(0.0, next_t - time.perf_counter()))
        done.wait(3.0)
        sub.undeclare()
        pub.undeclare()
    return lat


def router_hop() -> None:
    p = _port()
    direct = one_way(SessionSpec(listen=(f"tcp/127.0.0.1:{p}",)),
                     SessionSpec(listen=("tcp/127.0.0.1:0",), connect=(f"tcp/127.0.0.1:{p}",)))
    r = _port()
    router = subprocess.Popen([sys.executable, "-m", "gcs", "router", "--config", "configs/square4.yaml",
                               "--listen", f"tcp/127.0.0.1:{r}"], cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        time.sleep(1.5)
        client = SessionSpec(mode="client", listen=(), connect=(f"tcp/127.0.0.1:{r}",))
        via = one_way(client, client)
    finally:
        router.terminate()
        router.wait()
    for name, lat in (("peer to peer", direct), ("client -> router -> client", via)):
        q = statistics.quantiles(lat, n=100)
        print(f"  {name:28s} p50 {statistics.median(lat):7.0f} us   p99 {q[98]:7.0f} us   ({len(lat)} samples at 200 Hz)")


def main() -> None:
    signing_cost()
    print("\nZenoh one-way latency on loopback (separate processes for the router):")
    router_hop()


if __name__ == "__main__":
    main()
