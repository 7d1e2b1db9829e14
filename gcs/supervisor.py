"""Child processes of the launcher: started from pure command lines, always reaped.

Every child gets SWARMLINK_PARENT_PID so it dies with the launcher (PR_SET_PDEATHSIG), its output
goes to a log file in the run directory, and `Supervisor.__exit__` terminates, then kills, anything
still running: no orphan process, even when a child or the launcher itself fails.
"""
from __future__ import annotations

import argparse
import logging
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from gcs.errors import InputError
from gcs.scenario.ids import id_list, id_text
from gcs.scenario.model import ONE_PROCESS_EACH_UP_TO, per_host

from .lockstep import member_name
from .runtime import PARENT_PID_ENV

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ChildSpec:
    name: str  # e.g. "vehicle-1", "agent-1", "leader"
    role: str  # vehicle | agent | leader | web
    argv: tuple[str, ...]
    env: tuple[tuple[str, str], ...] = ()  # added to the launcher's environment (secrets stay off the command line)
    essential: bool = True  # False: its exit is logged and the swarm flies on (the web view)


@dataclass(frozen=True, kw_only=True)
class Parts:
    """What one `gcs up` runs of its swarm: all of it (the default), or a share of the ground side per machine
    (`--only leader,agents=1-2` here, `--only agents=3-4` there). Exactly one part coordinates: the one with
    `leader` (or `coordinator`) in its list; it starts the swarm, serves the topology and waits for every agent
    of every machine. Simulated vehicles run beside their agents."""

    leader: bool = True
    agents: tuple[int, ...] | None = None  # None: every agent of the scenario
    coordinator: bool = True
    whole: bool = True  # no --only: the whole swarm in this process tree

    ITEMS = ("leader", "agents=IDS", "coordinator")

    @classmethod
    def parse(cls, text: str, ids: tuple[int, ...]) -> "Parts":
        """`leader,agents=1-2`, `agents=3-4`, `coordinator` (InputError naming what it cannot read)."""
        leader = coordinator = False
        agents: tuple[int, ...] = ()
        in_agents = False  # agents=1,3-4: the ids after agents= run on past the commas
        for item in (x.strip() for x in text.split(",") if x.strip()):
            more_ids = in_agents and item.replace("-", "").isdigit()
            if item == "leader":
                leader = True
            elif item == "coordinator":
                coordinator = True
            elif item.startswith("agents=") or more_ids:
                try:
                    agents += id_list(item.split("=", 1)[1] if item.startswith("agents=") else item)
                except argparse.ArgumentTypeError as exc:
                    raise InputError(f"--only {text}: {item}: {exc}") from None
            elif item.startswith(("agent=", "agent ")):
                raise InputError(f"--only {text}: {item!r}: write agents=IDS (e.g. agents=3 or agents=1-2)")
            else:
                raise InputError(f"--only {text}: unknown part {item!r} (expected a list of "
                                 f"{', '.join(cls.ITEMS)})")
            in_agents = item.startswith("agents=") or more_ids
        unknown = sorted(set(agents) - set(ids))
        if unknown:
            raise InputError(f"--only {text}: no agent with id {id_text(unknown)} in the scenario (ids are "
                             f"{id_text(list(ids))})")
        if not (leader or coordinator or agents):
            raise InputError(f"--only {text}: nothing to run (expected {', '.join(cls.ITEMS)})")
        return cls(leader=leader, agents=tuple(sorted(set(agents))), coordinator=coordinator or leader, whole=False)

    def agent_ids(self, ids: tuple[int, ...]) -> tuple[int, ...]:
        return ids if self.agents is None else tuple(i for i in ids if i in self.agents)

    def describe(self, ids: tuple[int, ...]) -> str:
        if self.whole:
            return "the whole swarm"
        mine = self.agent_ids(ids)
        what = (["the leader"] if self.leader else []) + ([f"agents {id_text(list(mine))}"] if mine else [])
        return ", ".join(what) + (" (coordinating the start and the topology)" if self.coordinator else "")


# measured on 2 cores (bench_scale --agents-per-process 1): 8 one-agent processes keep real time; 12 pass at 99.0 Hz
# with a state age p99 of 0.2 s and skipped ticks; 16 do not settle
AGENT_PROCESSES_PER_CORE = 4


def crowding(n_agents: int, agents_per_process: int | None, cores: int) -> str | None:
    """Why a real-time SITL swarm of one-agent processes will not keep up on this machine (None if it should, or
    when the launcher hosts them itself: auto)."""
    if agents_per_process is None:
        return None
    processes = -(-n_agents // agents_per_process)
    if agents_per_process > 1 or processes <= AGENT_PROCESSES_PER_CORE * cores:
        return None
    return (f"{processes} agent processes on {cores} cores will not keep real time (about {AGENT_PROCESSES_PER_CORE} "
            f"per core do): host them with sim.agents_per_process (e.g. --set sim.agents_per_process="
            f"{per_host(n_agents)}), or fly with --lockstep")


def host_groups(ids: tuple[int, ...], per_process: int | None, *, lockstep: bool = False) -> list[tuple[int, ...]]:
    """The vehicles of each simvehicle process, or the agents of each agent process: `per_process` each, or (None:
    auto) one each for small swarms and otherwise as few hosts as hold them, of equal size (each host's wake, its
    Zenoh session and its batched step are shared). In lockstep auto is always as few hosts as hold them: every
    member costs each round of the clock, and hosted or alone an agent's records are the same."""
    if per_process is None:
        per_process = 1 if len(ids) <= ONE_PROCESS_EACH_UP_TO and not lockstep else per_host(len(ids))
    return [ids[k:k + per_process] for k in range(0, len(ids), per_process)]


vehicle_groups = host_groups


def hosting(n: int, vehicle_processes: int, agent_processes: int, auto: bool) -> str:
    """How this part hosts its swarm, for the log and the live table."""
    vehicles = f"{n} vehicles in {vehicle_processes} simvehicle process(es)" if vehicle_processes else \
        f"{n} vehicles not started here"
    return f"{vehicles}, {n} agents in {agent_processes} process(es)" + (" (sim.agents_per_process: auto)"
                                                                         if auto else "")


def _ids_arg(group: tuple[int, ...]) -> tuple[str, ...]:
    if len(group) == 1:
        return ("--id", str(group[0]))
    return ("--ids", id_text(group))


def swarm_commands(config: str, overrides: tuple[str, ...], ids: tuple[int, ...], run_dir: Path,
                   agent_links: dict[int, str] | None = None,
                   vehicles: list[tuple[int, ...]] | None = None,
                   agents_per_process: int | None = 1, *, all_ids: tuple[int, ...] | None = None, leader: bool = True,
                   zenoh: tuple[str, ...] = (), lockstep: bool = False) -> list[ChildSpec]:
    """The command lines of a swarm, or of this part of it (pure): agents `ids` (of the scenario's `all_ids`), the
    leader if asked for. With `agent_links` (agent id -> connection string) the MAVLink links are emulated: a relay
    sits between each vehicle and its agent. `vehicles` groups the simulated vehicles into processes (default: one
    each; [] for vehicles Swarmlink did not start). `zenoh`: the leader's and agents' --zenoh-* flags."""
    sets = tuple(x for o in overrides for x in ("--set", o))
    py = sys.executable
    out = []
    if agent_links:
        out.append(ChildSpec("relay", "relay", (py, "-m", "gcs", "relay", "--config", config, "--run-dir", str(run_dir))
                             + sets))
    for group in [(i,) for i in ids] if vehicles is None else vehicles:
        name = member_name("vehicle", group)
        out.append(ChildSpec(name, "vehicle", (py, "-m", "simvehicle", "--config", config, *_ids_arg(group),
                                               "--run-dir", str(run_dir)) + sets))
    if leader:
        out.append(ChildSpec("leader", "leader", (py, "-m", "gcs", "leader", "--config", config) + sets + zenoh))
    position = {i: k for k, i in enumerate(all_ids or ids)}
    for group in host_groups(ids, agents_per_process, lockstep=lockstep):
        links = tuple(x for i in group for x in ("--set", f"agents.{position[i]}.mavlink.connection={agent_links[i]}")) \
            if agent_links else ()
        name = member_name("agent", group)
        out.append(ChildSpec(name, "agent", (py, "-m", "gcs", "agent", "--config", config, *_ids_arg(group),
                                             "--run-dir", str(run_dir)) + sets + links + zenoh))
    return out



def death(returncode: int, lived_s: float) -> str:
    """How a child ended, as systemd says it: `killed by SIGKILL after 8.0 s`, `exited with code 1 after 2.3 s`."""
    if returncode < 0:
        try:
            name = signal.Signals(-returncode).name
        except ValueError:
            name = f"signal {-returncode}"
        return f"killed by {name} after {lived_s:.1f} s"
    return f"exited with code {returncode} after {lived_s:.1f} s"


@dataclass
class RestartBudget:
    """At most `max_restarts` restarts of one child within `window_s` (systemd's StartLimitBurst and
    StartLimitIntervalSec); pure, on the caller's clock."""

    max_restarts: int
    window_s: float
    restarts: dict[str, list[float]] = field(default_factory=dict)

    def take(self, name: str, now: float) -> int | None:
        """The restart's number within the window if one is left (and counts it), else None."""
        recent = [t for t in self.restarts.get(name, []) if now - t < self.window_s]
        if len(recent) >= self.max_restarts:
            self.restarts[name] = recent
            return None
        self.restarts[name] = recent + [now]
        return len(recent) + 1


class Supervisor:
    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: dict[str, tuple[ChildSpec, subprocess.Popen]] = {}
        self.expected_exit: set[str] = set()
        self.started_at: dict[str, float] = {}

    def death(self, name: str) -> str:
        """How the child `name` ended (it has)."""
        code = self.procs[name][1].returncode
        return death(code if code is not None else 0, time.monotonic() - self.started_at.get(name, time.monotonic()))

    def restart(self, name: str) -> None:
        """Start the child `name` again with the same command line; its log goes on in the same file."""
        self.expected_exit.discard(name)
        self.start(self.procs[name][0], append=True)

    def start(self, spec: ChildSpec, append: bool = False) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, **dict(spec.env), **{PARENT_PID_ENV: str(os.getpid())})
        self.started_at[spec.name] = time.monotonic()
        with (self.log_dir / f"{spec.name}.log").open("ab" if append else "wb") as out:
            # A session of its own: a terminal's Ctrl-C reaches only the launcher, which lands the swarm in order.
            proc = subprocess.Popen(spec.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True)
        self.procs[spec.name] = (spec, proc)
        log.debug("started %s (pid %d)", spec.name, proc.pid)

    def crashed(self) -> list[tuple[str, int]]:
        """Essential children that exited while they were still expected to run (others are logged once)."""
        out = []
        for name, (spec, p) in self.procs.items():
            if name in self.expected_exit or p.poll() is None:
                continue
            if spec.essential:
                out.append((name, p.returncode))
            else:
                self.expected_exit.add(name)
                log.warning("%s exited (code %s); the swarm flies on without it. The end of its log:\n%s",
                            name, p.returncode, self.log_tail(name))
        return out

    def ended(self, name: str) -> bool:
        """The child `name` was started and has exited (False before it starts)."""
        entry = self.procs.get(name)
        return entry is not None and entry[1].poll() is not None

    def running(self, role: str | None = None) -> list[str]:
        return [n for n, (s, p) in self.procs.items() if p.poll() is None and (role is None or s.role == role)]

    def signal_role(self, role: str, sig: int = signal.SIGTERM) -> None:
        for name, (spec, proc) in self.procs.items():
            if spec.role == role and proc.poll() is None:
                self.expected_exit.add(name)
                proc.send_signal(sig)

    def wait_role(self, role: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self.running(role):
                return True
            time.sleep(0.05)
        return not self.running(role)

    def stop_all(self, grace_s: float = 3.0) -> None:
        for name, (_, proc) in self.procs.items():
            self.expected_exit.add(name)
            if proc.poll() is None:
                proc.terminate()
        deadline = time.monotonic() + grace_s
        for name, (_, proc) in self.procs.items():
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop within %.0f s; killing it", name, grace_s)
                proc.kill()
                proc.wait()

    def log_tail(self, name: str, lines: int = 5) -> str:
        try:
            text = (self.log_dir / f"{name}.log").read_text(errors="replace")
        except OSError:
            return "(no log)"
        return "\n".join("    " + line for line in text.splitlines()[-lines:])

    def returncodes(self) -> dict[str, int | None]:
        return {name: p.returncode for name, (_, p) in self.procs.items()}

    def __enter__(self) -> "Supervisor":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
