"""Issue 31: the least a tick can cost per agent on the wire alone, nothing decoded or computed: what the CPU-per-agent
target (bench_scale's agent + vehicle, in % of a core) has to fit above, measured on this machine.

One process, real loopback UDP sockets and a real Zenoh session (a client of a router in a child process, as a
`gcs up` host is, where a subscriber of every estimate stands for the launcher's monitor), the traffic of one
control period of a hosted swarm of N at its sizes, repeated: each vehicle sends its two fixed-rate frames
(LOCAL_POSITION_NED, ATTITUDE_QUATERNION, one datagram each, as PX4 does) from its own socket; each agent reads its
socket empty (two frames and the EAGAIN that ends the drain), sends its SET_ATTITUDE_TARGET and puts its estimate on
its own key, heard by its two co-hosted ring neighbours (a callback on Zenoh's own thread, as `Latest(direct=True)`
declares it, that only takes the payload); each vehicle reads its setpoint. CPU time of this process (all threads:
Zenoh's too) per phase, per agent per period, and as % of one core at 100 Hz.

    python bench/bench_io_floor.py [--agents 32] [--periods 3000] [--repeats 5]
"""
from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs.bus.messages import Estimate  # noqa: E402
from gcs.bus.session import SessionSpec, open_session  # noqa: E402

import numpy as np  # noqa: E402
import zenoh  # noqa: E402

# whole MAVLink 2 frames, unsigned: header 10 + payload + CRC 2
LOCAL_POSITION_NED_LEN, ATTITUDE_QUATERNION_LEN, SET_ATTITUDE_TARGET_LEN = 10 + 28 + 2, 10 + 48 + 2, 10 + 39 + 2
RATE_HZ = 100.0


def socket_pairs(n: int) -> list[tuple[socket.socket, socket.socket]]:
    """(agent, vehicle) sockets on 127.0.0.1, each connected to the other, non-blocking."""
    pairs = []
    for _ in range(n):
        a, v = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        a.bind(("127.0.0.1", 0))
        v.bind(("127.0.0.1", 0))
        a.connect(v.getsockname())
        v.connect(a.getsockname())
        a.setblocking(False)
        v.setblocking(False)
        pairs.append((a, v))
    return pairs


def drain(sock: socket.socket) -> int:
    got = 0
    while True:
        try:
            sock.recv(2048)
        except BlockingIOError:
            return got
        got += 1


def one_run(n: int, periods: int, session) -> dict[str, float]:
    """CPU seconds per phase over `periods` periods of n agents."""
    pairs = socket_pairs(n)
    heard = [0]

    def on_sample(sample) -> None:
        if len(sample.payload.to_bytes()) == Estimate.LAYOUT.size:
            heard[0] += 1

    pubs = [session.declare_publisher(f"bench/floor/{i}") for i in range(n)]
    subs = [session.declare_subscriber(f"bench/floor/{j}", zenoh.handlers.Callback(on_sample, indirect=False))
            for i in range(n)
            for j in ((i - 1) % n, (i + 1) % n)]  # each agent hears its two ring neighbours
    position, attitude, setpoint = bytes(LOCAL_POSITION_NED_LEN), bytes(ATTITUDE_QUATERNION_LEN), \
        bytes(SET_ATTITUDE_TARGET_LEN)
    estimate = Estimate(1, time.time(), np.ones(3), np.zeros(3), np.zeros(3)).encode()
    cpu = {"vehicle: telemetry sends": 0.0, "agent: MAVLink drain": 0.0, "agent: setpoint send": 0.0,
           "agent: estimate put": 0.0, "vehicle: setpoint drain": 0.0}
    clock = time.process_time
    for _ in range(periods):
        t = clock()
        for _, v in pairs:
            v.send(position)
            v.send(attitude)
        t1 = clock()
        cpu["vehicle: telemetry sends"] += t1 - t
        got = sum(drain(a) for a, _ in pairs)
        t2 = clock()
        cpu["agent: MAVLink drain"] += t2 - t1
        for a, _ in pairs:
            a.send(setpoint)
        t3 = clock()
        cpu["agent: setpoint send"] += t3 - t2
        for p in pubs:
            p.put(estimate)
        t4 = clock()
        cpu["agent: estimate put"] += t4 - t3
        got += sum(drain(v) for _, v in pairs)
        cpu["vehicle: setpoint drain"] += clock() - t4
        assert got == 3 * n, f"{got} datagrams of {3 * n}"
    time.sleep(0.2)  # the last puts' callbacks
    for s in subs:
        s.undeclare()
    for p in pubs:
        p.undeclare()
    for a, v in pairs:
        a.close()
        v.close()
    assert heard[0] >= 2 * n * periods * 0.99, f"{heard[0]} estimates heard of {2 * n * periods}"
    return cpu


ROUTER = """
import sys, time
sys.path.insert(0, {root!r})
from gcs.bus.session import SessionSpec, open_session
heard = [0]
with open_session(SessionSpec(mode="router", listen=("tcp/127.0.0.1:{port}",))) as s:
    sub = s.declare_subscriber("bench/floor/*", lambda sample: heard.__setitem__(0, heard[0] + 1))
    print("ready", flush=True)
    sys.stdin.read()  # until the bench closes it
    sub.undeclare()
    print(heard[0], flush=True)
"""


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--agents", type=int, default=32)
    ap.add_argument("--periods", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    port = free_tcp_port()
    router = subprocess.Popen([sys.executable, "-c", ROUTER.format(root=str(ROOT), port=port)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    runs = []
    try:
        assert router.stdout.readline().strip() == "ready"
        with open_session(SessionSpec(mode="client", listen=(), connect=(f"tcp/127.0.0.1:{port}",))) as session:
            time.sleep(0.5)  # the router's interest in bench/floor/* has reached this session
            one_run(args.agents, 200, session)  # warm-up
            for _ in range(args.repeats):
                runs.append(one_run(args.agents, args.periods, session))
        out, _ = router.communicate("", timeout=30)
    finally:
        if router.poll() is None:
            router.kill()
    remote = int(out.split()[-1])
    print(f"the router's subscriber heard {remote} of {args.agents * (200 + args.repeats * args.periods)} estimates")
    per = lambda cpu_s: cpu_s / (args.agents * args.periods) * 1e6  # noqa: E731  us per agent per period
    print(f"the wire alone, {args.agents} agents, median of {args.repeats} x {args.periods} periods "
          f"(CPU of all threads; % of a core at {RATE_HZ:.0f} Hz per agent):")
    totals = {"agent": 0.0, "vehicle": 0.0}
    for phase in runs[0]:
        us = statistics.median(per(r[phase]) for r in runs)
        totals[phase.split(":")[0]] += us
        print(f"  {phase:26s} {us:6.1f} us  {us * RATE_HZ / 1e4:5.2f} %")
    for side, us in totals.items():
        print(f"  {side + ' side, all phases':26s} {us:6.1f} us  {us * RATE_HZ / 1e4:5.2f} %")
    both = sum(totals.values())
    print(f"  {'both':26s} {both:6.1f} us  {both * RATE_HZ / 1e4:5.2f} %")


if __name__ == "__main__":
    main()
