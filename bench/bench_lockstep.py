"""Issue 31.2: what one round of the lockstep clock costs, and how fast square4 flies in lockstep.

Part 1, the round: members that do nothing but wait (real processes, real Zenoh sessions, the real
`Coordinator` and `LockstepClock`), taking turns at distinct instants, so every wake is one round (wait ->
coordinator -> grant). Two placements of the coordinator side by side in one run:
  - `router child`: the coordinator is a client of a separate `gcs router` process (as `gcs up --lockstep` ran
    before): a round crosses the router twice each way;
  - `router in coordinator`: the coordinator's own session is the router the members connect to.
Part 2, the flight: `gcs up configs/square4.yaml --lockstep --duration D`, its summary's real-time factor (simulated
seconds per wall second of the clocked flight) and its grants, and the end-to-end wall time of the command.

    python bench/bench_lockstep.py [--rounds 3000] [--members 3] [--repeat 3] [--flights 3] [--duration 10]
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import zenoh  # noqa: E402

from gcs.lockstep import Coordinator, member_name  # noqa: E402

SWARM = "bench-lockstep"
PERIOD_S = 0.001

MEMBER = r"""
import sys, zenoh
from gcs.lockstep import LockstepClock, clock_session_config
endpoint, name, phase, period, rounds = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
with zenoh.open(clock_session_config((endpoint,))) as s:
    clock = LockstepClock(s, "bench-lockstep", name, 0.0)
    clock.join()
    for k in range(1, rounds + 1):
        clock.sleep_until(phase + k * period)
    clock.close()
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_listening(port: int) -> None:
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise SystemExit(f"nothing listens on {port}")


def _config(mode: str, endpoint: str) -> zenoh.Config:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints" if mode == "router" else "connect/endpoints", json.dumps([endpoint]))
    return cfg


def rounds_once(placement: str, members: int, rounds: int) -> float:
    """Wall seconds per round, `members` processes each waking `rounds` times at its own phase."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = None
    if placement == "router child":
        router = subprocess.Popen([sys.executable, "-m", "gcs", "router", "--config", "configs/square4.yaml",
                                   "--listen", endpoint], cwd=ROOT, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL)
        _wait_listening(port)
        cfg = _config("client", endpoint)
    else:
        cfg = _config("router", endpoint)
    names = [member_name("m", (k + 1,)) for k in range(members)]
    procs = []
    try:
        with zenoh.open(cfg) as session:
            coordinator = Coordinator(session, SWARM, names)
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            t0 = time.monotonic()
            procs = [subprocess.Popen([sys.executable, "-c", MEMBER, endpoint, name, str(k * PERIOD_S / members),
                                       str(PERIOD_S), str(rounds)], cwd=ROOT, env=env)
                     for k, name in enumerate(names)]
            started = None
            while any(p.poll() is None for p in procs):
                if started is None and coordinator.grants > 0:
                    started = (time.monotonic(), coordinator.grants)
                time.sleep(0.01)
            t1 = time.monotonic()
            grants = coordinator.grants - (started[1] if started else 0)
            wall = t1 - (started[0] if started else t0)
            coordinator.close()
            if any(p.returncode for p in procs):
                raise SystemExit("a member failed")
            return wall / max(grants, 1)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
        if router is not None:
            router.terminate()
            router.wait(10)


def flight_once(duration: float, instance: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "gcs", "up", "configs/square4.yaml", "--lockstep", "--duration",
                            str(duration), "--run-dir", str(run_dir), "--instance", str(instance)], cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.monotonic() - t0
        clock = json.loads((run_dir / "summary.json").read_text())["clock"]
        return {"code": r.returncode, "command_s": wall, **clock}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3000, help="wakes of each member")
    ap.add_argument("--members", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--flights", type=int, default=3, help="square4 lockstep flights (0: none)")
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--instance", type=int, default=61)
    args = ap.parse_args()
    placements = ("router child", "router in coordinator")
    per_round: dict[str, list[float]] = {p: [] for p in placements}
    for _ in range(args.repeat):
        for p in placements:  # side by side, alternating
            per_round[p].append(rounds_once(p, args.members, args.rounds))
    if args.repeat:
        print(f"lockstep round, {args.members} idle members, {args.rounds} wakes each, {args.repeat} runs:")
        for p in placements:
            xs = per_round[p]
            print(f"  {p:22s} median {1e3 * statistics.median(xs):.3f} ms per round "
                  f"({1e3 * min(xs):.3f}-{1e3 * max(xs):.3f})")
        a, b = (statistics.median(per_round[p]) for p in placements)
        print(f"  ratio router child / router in coordinator: {a / b:.2f}")
    flights = [flight_once(args.duration, args.instance) for _ in range(args.flights)]
    if flights:
        rtf = [f["real_time_factor"] for f in flights]
        print(f"square4 in lockstep, {args.duration:g} s, {len(flights)} flights: real-time factor median "
              f"{statistics.median(rtf):.2f} ({min(rtf):.2f}-{max(rtf):.2f}); simulated {flights[0]['sim_s']:.1f} s "
              f"in {statistics.median(f['wall_s'] for f in flights):.1f} s of clocked wall, "
              f"{statistics.median(f['grants'] for f in flights):.0f} grants; the whole command "
              f"{statistics.median(f['command_s'] for f in flights):.1f} s; exit codes {[f['code'] for f in flights]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
