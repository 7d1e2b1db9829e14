"""Flying over real links (issue 10): real `gcs up` square4 flights through the emulated links of the
`links:` section (the UDP relay and the agents' delay lines), compensation on and off, one row per agent;
and (issue 5) the cost of MAVLink 2 signing per message and the latency a Zenoh router hop adds.

    python bench/bench_links.py [--flights] [--duration 20] [--cases clean,30ms,...] [--only-flights]
Prints the figures of each flight (and medians for the micro-benchmarks); asserts nothing.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import socket
import tempfile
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


# name -> (overrides); "each way" = both directions of every agent's MAVLink link
CASES: dict[str, tuple[str, ...]] = {
    "clean": (),
    "20% loss": ("links.mavlink.loss=0.2",),
    "30 ms": ("links.mavlink.delay_ms=30",),
    "60 ms": ("links.mavlink.delay_ms=60",),
    "100 ms": ("links.mavlink.delay_ms=100",),
    "30+-10 ms 10% bursty": ("links.mavlink.delay_ms=30", "links.mavlink.jitter_ms=10",
                              "links.mavlink.burst={p_enter: 0.02, p_leave: 0.18, loss_in_burst: 1.0}"),
    "50+-10 ms 10% loss": ("links.mavlink.delay_ms=50", "links.mavlink.jitter_ms=10", "links.mavlink.loss=0.1"),
}
COMPENSATION = {"on": (), "off": ("control.delay_compensation=off",)}


def fly(overrides: tuple[str, ...], duration: float) -> dict:
    """One real gcs up flight on ports of its own; its summary.json."""
    sys.path.insert(0, str(ROOT / "tests"))
    from integration.conftest import scenario_copy  # free ports, as the tests do

    tmp = Path(tempfile.mkdtemp(prefix="bench-links-"))
    cfg = scenario_copy(tmp)
    sets = [x for o in overrides for x in ("--set", o)]
    r = subprocess.run([sys.executable, "-m", "gcs", "up", str(cfg), "--duration", str(duration), "--run-dir",
                        str(tmp / "run"), *sets], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                       timeout=duration + 120)
    summary = tmp / "run" / "summary.json"
    if not summary.exists():
        raise RuntimeError(f"gcs up {' '.join(overrides)} wrote no summary (exit {r.returncode}): {r.stderr[-600:]}")
    return json.loads(summary.read_text())


def flights(cases: list[str], duration: float) -> None:
    print(f"square4 over emulated MAVLink links, real gcs up flights of {duration:g} s, one row per agent "
          f"(load average {os.getloadavg()[0]:.2f}); targets: 30 ms <= 5 cm / 2.5 s, 50+-10 ms + 10 % loss "
          "<= 8 cm / 3 s, 100 ms <= 15 cm / 4 s")
    head = (f"{'link':24s} {'comp':4s} {'id':>2} {'settle0.1_s':>11} {'steady_max_cm':>13} {'rtt_p50_ms':>10} "
            f"{'age_p50_ms':>10} {'tele_loss':>9} {'sp_loss':>7} {'horizon_ms':>10} {'passed':>6}")
    print(head)
    for name in cases:
        for comp, extra in COMPENSATION.items():
            if name == "clean" and comp == "off":
                continue
            try:
                s = fly(CASES[name] + extra, duration)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                print(f"{name:24s} {comp:4s} flight failed: {exc}")
                continue

            def f(x, fmt):
                return "-" if x is None else format(x, fmt)
            for a in s["agents"]:
                print(f"{name:24s} {comp:4s} {a['id']:>2} {f(a.get('settle_time_0p1_s'), '11.2f')} "
                      f"{f(None if a.get('steady_max_m') is None else 100 * a['steady_max_m'], '13.1f')} "
                      f"{f(a.get('rtt_p50_ms'), '10.1f')} {f(a.get('state_age_p50_ms'), '10.1f')} "
                      f"{f(a.get('telemetry_loss'), '9.3f')} {f(a.get('setpoint_loss'), '7.3f')} "
                      f"{f(a.get('prediction_horizon_p50_ms'), '10.1f')} {('yes' if s['passed'] else 'no'):>6}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma list of: {', '.join(CASES)}")
    ap.add_argument("--only-flights", action="store_true", help="skip the signing and router micro-benchmarks")
    args = ap.parse_args()
    flights([c.strip() for c in args.cases.split(",") if c.strip()], args.duration)
    if args.only_flights:
        return
    print()
    signing_cost()
    print("\nZenoh one-way latency on loopback (separate processes for the router):")
    router_hop()


if __name__ == "__main__":
    main()
