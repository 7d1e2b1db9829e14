"""Test harness: a real `python -m simvehicle` subprocess on free ports, and a small pymavlink (sans-IO) client."""
from __future__ import annotations

import math
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER, mavlink2

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / "configs" / "square4.yaml"


def _udp_port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    return True


def free_port_bases(span: int = 4) -> tuple[int, int]:
    """Two port ranges [base, base + span) that are free now and do not overlap."""
    rng = random.Random()
    while True:
        v = rng.randrange(20000, 60000, 16)
        g = v + 8
        if all(_udp_port_free(p) for p in (*range(v, v + span), *range(g, g + span))):
            return v, g


@dataclass
class Received:
    t: float
    msg: "mavlink2.MAVLink_message"


@dataclass
class MavClient:
    """A ground-side peer: binds `local_port` (0 = ephemeral) and talks to the vehicle port."""

    vehicle_port: int
    local_port: int = 0
    sysid: int = GCS_SYSTEM_ID
    log: list[Received] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", self.local_port))
        self.sock.settimeout(0.02)
        self.codec = MavCodec(self.sysid, MAV_COMP_ID_MISSIONPLANNER)
        self.mav = self.codec.mav
        self.dest = ("127.0.0.1", self.vehicle_port)

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        self.sock.sendto(self.codec.encode(msg), self.dest)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.dest)

    def pump(self, duration: float) -> None:
        end = time.monotonic() + duration
        while True:
            remaining = end - time.monotonic()
            if remaining <= 0:
                return
            self.sock.settimeout(min(0.02, remaining))
            try:
                data, _ = self.sock.recvfrom(65535)
            except (socket.timeout, BlockingIOError):
                continue
            now = time.monotonic()
            for m in self.codec.decode(data).messages:
                self.log.append(Received(now, m))

    def wait_for(
        self, kind: str, pred: Callable[["mavlink2.MAVLink_message"], bool] = lambda m: True, timeout: float = 3.0,
        since: float | None = None,
    ) -> "mavlink2.MAVLink_message":
        """The first message of `kind` received after `since` (default: ever) matching `pred`, within `timeout`."""
        start = -math.inf if since is None else since
        deadline = time.monotonic() + timeout
        while True:
            for r in self.log:
                if r.t >= start and r.msg.get_type() == kind and pred(r.msg):
                    return r.msg
            if time.monotonic() > deadline:
                raise AssertionError(f"no {kind} matching the predicate within {timeout} s")
            self.pump(0.02)

    def connect(self, timeout: float = 10.0) -> "mavlink2.MAVLink_message":
        """From an ephemeral port: send GCS heartbeats until the vehicle (maybe still starting) answers."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
            try:
                return self.wait_for("HEARTBEAT", timeout=0.3)
            except AssertionError:
                continue
        raise AssertionError(f"vehicle on port {self.vehicle_port} did not answer within {timeout} s")

    def latest(self, kind: str) -> "mavlink2.MAVLink_message":
        for r in reversed(self.log):
            if r.msg.get_type() == kind:
                return r.msg
        raise AssertionError(f"no {kind} received")

    def command(self, cmd: int, *params: float, target: int = 1, timeout: float = 2.0) -> "mavlink2.MAVLink_message":
        p = list(params) + [0.0] * (7 - len(params))
        t0 = time.monotonic()
        self.send(self.mav.command_long_encode(target, 1, cmd, 0, *p))
        return self.wait_for("COMMAND_ACK", lambda m: m.command == cmd, timeout, since=t0)

    def setpoint(self, q=(1.0, 0.0, 0.0, 0.0), thrust: float = 0.0, mask: int = ATTITUDE_THRUST_TYPE_MASK,
                 target: int = 1) -> None:
        self.send(self.mav.set_attitude_target_encode(0, target, 1, mask, list(q), 0.0, 0.0, 0.0, thrust))

    def stream_setpoints(self, duration: float, thrust: float = 0.0, period: float = 0.05) -> None:
        end = time.monotonic() + duration
        while time.monotonic() < end:
            self.setpoint(thrust=thrust)
            self.pump(period)

    def close(self) -> None:
        self.sock.close()


@dataclass
class VehicleProcess:
    proc: subprocess.Popen
    vehicle_port: int
    gcs_port: int
    log_file: "tempfile._TemporaryFileWrapper"

    def output(self) -> str:
        self.log_file.seek(0)
        return self.log_file.read()

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()


def start_vehicle(*overrides: str, agent_id: int = 1, run_dir: Path | None = None) -> VehicleProcess:
    """`run_dir`: where the vehicle writes its flight log (and serves it over the log protocol)."""
    vbase, gbase = free_port_bases()
    args = [sys.executable, "-m", "simvehicle", "--config", str(CONFIG), "--id", str(agent_id),
            "--set", f"mavlink.vehicle_base_port={vbase}", "--set", f"mavlink.gcs_base_port={gbase}"]
    if run_dir is not None:
        args += ["--run-dir", str(run_dir)]
    if not any(o.startswith("mavlink.gcs_link") for o in overrides):
        args += ["--set", "mavlink.gcs_link=false"]  # the GCS port has tests of its own, on ports of their own
    for o in overrides:
        args += ["--set", o]
    log_file = tempfile.TemporaryFile("w+")  # a file, not a pipe: a chatty child can never block on it
    proc = subprocess.Popen(args, cwd=ROOT, stdout=log_file, stderr=subprocess.STDOUT, text=True)
    return VehicleProcess(proc, vbase + agent_id - 1, gbase + agent_id - 1, log_file)
