"""Helpers for tests that start real processes on 127.0.0.1."""
from __future__ import annotations

import os
import random
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]


def _ephemeral_low() -> int:
    """The lowest port the kernel hands out to sockets bound to port 0 (Linux: 32768)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


_RNG = random.Random(os.getpid() ^ time.monotonic_ns())


def free_port_block(n: int, kind: int = socket.SOCK_DGRAM) -> int:
    """A base port such that base .. base + n - 1 are free now (UDP or TCP), below the ephemeral range: a port
    the kernel gives some other socket bound to port 0 (a Zenoh link, a udpout) can never be taken from a test
    between this check and the bind."""
    top = _ephemeral_low() - n - 1
    for _ in range(500):
        base = _RNG.randrange(20000, top)
        socks = []
        try:
            for k in range(n):
                t = socket.socket(socket.AF_INET, kind)
                socks.append(t)
                t.bind(("127.0.0.1", base + k))
            return base
        except OSError:
            continue
        finally:
            for t in socks:
                t.close()
    raise RuntimeError("no free port block")


QUICK_LANDING_MPS = 1.5  # PX4 allows up to 4 m/s; the descent at its default 0.7 m/s is the paper flight's


def scenario_copy(tmp_path: Path, source: str = "configs/square4.yaml", mutate=None,
                  land_speed_mps: float | None = QUICK_LANDING_MPS) -> Path:
    """The scenario with ports of its own, so tests never collide with a user's swarm, landing at `land_speed_mps`
    where the scenario does not say (CI's time: a 3 m descent in 2 s instead of 4.3 s; None keeps the default)."""
    raw = yaml.safe_load((ROOT / source).read_text())
    if land_speed_mps is not None:
        raw.setdefault("vehicle", {}).setdefault("land_speed_mps", land_speed_mps)
    n = len(raw["agents"])
    raw.setdefault("mavlink", {})
    base = free_port_block(4 * n + 1)  # one block for all of them: blocks chosen apart could overlap each other
    m = raw["mavlink"]
    m["vehicle_base_port"], m["gcs_base_port"], m["gcs_link_base_port"], m["relay_base_port"] = (
        base, base + n, base + 2 * n, base + 3 * n)
    m["gcs_link_remote_port"] = base + 4 * n
    raw.setdefault("zenoh", {})["launcher_port"] = free_port_block(1, socket.SOCK_STREAM)
    raw["swarm_id"] = f"test{os.getpid()}x{time.monotonic_ns() % 10**6}"
    if mutate:
        mutate(raw)
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


ROLES = ["launcher", "leader", "cli", "agent1", "agent2", "agent3", "agent4"]  # square4's logins


def tcp_port() -> int:
    return free_port_block(1, socket.SOCK_STREAM)


def users_file(path: Path, names: list[str]) -> Path:
    """A users/credentials file (`user:password` lines) where each user's password is `pw-<user>`."""
    path.write_text("".join(f"{u}:pw-{u}\n" for u in names))
    return path


def start_router(cfg: Path, *args: str) -> subprocess.Popen:
    """`gcs router` for this scenario; its log goes next to the scenario file."""
    log = open(cfg.parent / f"router-{time.monotonic_ns()}.log", "w")
    try:
        return subprocess.Popen([sys.executable, "-m", "gcs", "router", "--config", str(cfg), *args], cwd=ROOT,
                                stdout=log, stderr=subprocess.STDOUT, text=True)
    finally:
        log.close()


def wait_listening(port: int, timeout: float = 10.0) -> None:
    def up() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0
    assert wait_for(up, timeout), f"router not listening on {port}"


@pytest.fixture
def routers():
    """Router processes a test started; each is stopped at the end."""
    procs: list[subprocess.Popen] = []
    yield procs
    for p in procs:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def processes_mentioning(text: str) -> list[int]:
    """PIDs whose command line contains `text` (to prove nothing was left behind)."""
    pids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd:
            pids.append(int(d.name))
    return pids


def wait_for(predicate, timeout: float, interval: float = 0.1) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


@pytest.fixture
def launch():
    """Start `gcs ...` as a real process; everything it started is killed at the end regardless."""
    procs: list[tuple[subprocess.Popen, str]] = []

    def start(*args: str, marker: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", "gcs", *args], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
        procs.append((p, marker))
        return p

    yield start
    for p, marker in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        for pid in processes_mentioning(marker):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
