"""What `gcs up --lockstep` adds to a launch: every process on Zenoh through a router of the launcher's (so a
step's messages reach their readers before the grant that follows them), the simulated clock's epoch, and
the checks of what lockstep cannot run."""
from __future__ import annotations

import logging
import socket
import sys
import threading
import time
from typing import Iterable

from .scenario.model import Scenario, ScenarioError
from .supervisor import ChildSpec, Supervisor

log = logging.getLogger(__name__)

ROUTER_START_S = 10.0
DEPARTURE_POLL_S = 0.2


def lockstep_overrides(scenario: Scenario) -> tuple[str, ...]:
    """Scenario overrides for every process of a lockstep run: the router as the one Zenoh contact, and time 0."""
    z = scenario.zenoh
    router = f"tcp/{z.listen_host}:{z.launcher_port}"
    return ("sim.lockstep=true", "zenoh.mode=client", f"zenoh.connect=[{router}]", f"sim.epoch_s={time.time():.6f}")


def check_lockstep(scenario: Scenario) -> None:
    """What a lockstep run cannot do, with the key that asks for it."""
    z = scenario.zenoh
    if scenario.links.mavlink_active or scenario.links.zenoh_active:
        raise ScenarioError(f"{scenario.source}: links: emulated link delays run on the wall clock; fly them in real "
                            "time (without --lockstep), or in gcs sim, whose clock is simulated too")
    if z.credentials_file or z.tls_cert or z.tls_root_ca:
        raise ScenarioError(f"{scenario.source}: zenoh: a lockstep run uses the launcher's own router on "
                            "127.0.0.1, without logins or TLS; remove zenoh.credentials_file / tls_* to run it")


def check_split(scenario: Scenario, parts) -> None:
    """What a swarm split over machines (`--only`), or flying vehicles it did not start, cannot do, with the key."""
    if not parts.whole and scenario.sim.lockstep:
        raise ScenarioError(f"{scenario.source}: sim.lockstep: a lockstep run is one machine's (its clock is the "
                            "launcher's router); run it without --only")
    if not parts.whole and scenario.links.mavlink_active:
        raise ScenarioError(f"{scenario.source}: links.mavlink: the link relay runs beside the whole swarm; emulate "
                            "MAVLink links without --only, or impair the real network between the machines")
    if scenario.sim.vehicles == "external" and scenario.links.mavlink_active:
        custom = [a.id for a in scenario.agents if a.link.connection]
        if custom:
            raise ScenarioError(f"{scenario.source}: links.mavlink: agents {custom} give their own "
                                "mavlink.connection; the link relay sits on PX4 SITL's ports only")


def router_child(config: str, overrides: tuple[str, ...], scenario: Scenario) -> ChildSpec:
    z = scenario.zenoh
    sets = tuple(x for o in overrides for x in ("--set", o))
    return ChildSpec("router", "router", (sys.executable, "-m", "gcs", "router", "--config", config, "--listen",
                                          f"tcp/{z.listen_host}:{z.launcher_port}") + sets)


def wait_for_router(scenario: Scenario, sup: Supervisor) -> None:
    """Until the router accepts connections (or say why it did not)."""
    z = scenario.zenoh
    deadline = time.monotonic() + ROUTER_START_S
    while time.monotonic() < deadline:
        if sup.crashed():
            raise ScenarioError(f"{scenario.source}: the lockstep router exited:\n{sup.log_tail('router')}")
        try:
            with socket.create_connection((z.listen_host, z.launcher_port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise ScenarioError(f"{scenario.source}: the lockstep router is not listening on port {z.launcher_port} "
                        f"after {ROUTER_START_S:.0f} s")


class DepartureWatch:
    """Tells the lockstep coordinator of every member whose process has ended without leaving (a crash, SIGKILL, the
    OOM killer), so that the swarm's clock does not wait for it for ever: its wait becomes never (`leave`). A
    thread of the launcher's, since the launcher's own loop waits on the same clock."""

    def __init__(self, sup: Supervisor, coordinator, members: Iterable[str]) -> None:
        self.sup, self.coordinator = sup, coordinator
        self.members = set(members)
        self.gone: set[str] = set()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lockstep-departures", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(DEPARTURE_POLL_S):
            self.poll()

    def poll(self) -> None:
        with self._lock:
            for name in sorted(self.members - self.gone):
                if self.sup.ended(name):
                    self.gone.add(name)
                    log.info("lockstep: %s has ended; the clock no longer waits for it", name)
                    self.coordinator.leave(name)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
