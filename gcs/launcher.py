"""`gcs up`: a swarm, or this machine's part of one (`--only`), from one scenario file: its children, the
coordinator's flight (`gcs.topology.flight`), the live table and the run directory. `gcs start` is the
coordinator alone, for a swarm started by hand.

The part that coordinates runs the flight's state machine and tells the swarm on the bus: its stage (checking,
arming, flying, landing, aborted), the synchronised start, and a land or hold command. Every other part starts
its own children, shows the table and waits for its agents to land. Nothing here signals or kills a process it
did not start: vehicles it found (`sim.vehicles: external`) and agents of other machines hear the bus."""
from __future__ import annotations

import json
import logging
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .bus import keys
from .bus.agent_bus import START_MAX_BYTES
from .bus.latest import Latest
from .bus.messages import StartSignal, SwarmCommand
from .bus.session import open_session, session_spec_for
from .bus.start_messages import SwarmStage
from .launch_lockstep import DepartureWatch, router_child, wait_for_router
from .links.relay import agent_connection, relay_ports
from .lockstep import LAUNCHER_PHASE_S, Coordinator, LockstepClock, member_name
from .report.mcap_export import export_run_mcap
from .report.monitor import Monitor, gate_table, refusals
from .report.run_dirs import check_free_space, default_run_dir, mark_latest, prepare_run_dir, run_bytes
from .report.summary import format_table, summarise
from .runtime import ALWAYS, WARNINGS, Clock, StopFlag, SystemClock
from .scenario.model import Scenario
from .scenario.run_records import write_companion
from .supervisor import Parts, Supervisor, crowding, host_groups, hosting, swarm_commands, vehicle_groups
from .topology.broadcast import StageBroadcast
from .topology.faults import budget_of, children_died, finish_landings, orphan_landings, repair, scheduled_edits
from .topology.flight import Flight, Stage, SwarmView, signal_exit_code
from .topology.service import TopologyService
from .web.access import Listen
from .web.commands import foxglove_command, web_command

log = logging.getLogger(__name__)

STATUS_PERIOD_S = 1.0
LOOP_PERIOD_S = 0.01  # the launcher serves topology proposals at this period
LOCKSTEP_LOOP_PERIOD_S = 0.05  # in lockstep, in simulated time
SHUTDOWN_MARGIN_S = 5.0
AGENT_EXIT_S = 3.0  # for landed agents to write their records and exit before they are signalled
RECORDS_WAIT_S = 10.0  # for agents of another process tree to finish their records after landing


@dataclass(frozen=True, kw_only=True)
class Launch:
    """One `gcs up` (or `gcs start`): what it flies, which part of it, and where it writes."""

    scenario: Scenario
    config: str
    overrides: tuple[str, ...] = ()
    duration_s: float | None = None
    run_dir: Path | None = None
    parts: Parts = field(default_factory=Parts)
    web: Listen | None = None
    foxglove: Listen | None = None  # also serve the swarm live to Foxglove (`gcs foxglove`) there
    zenoh_mode: str | None = None
    zenoh_connect: tuple[str, ...] = ()
    json_summary: bool = False  # the summary as one JSON object on stdout (the tables then go to `out`, stderr)


@dataclass
class Outcome:
    t0: float | None = None
    code: int = 0  # before the criteria: 0, or why the flight did not run its course
    failure: str | None = None
    extra: dict = field(default_factory=dict)


def run_up(launch: Launch, stop: StopFlag, out=sys.stdout) -> int:
    sc, parts = launch.scenario, launch.parts
    run_dir = launch.run_dir or default_run_dir(sc)
    ids = parts.agent_ids(sc.ids) if not parts.whole else sc.ids
    check_free_space(run_dir, run_bytes(len(ids), sc.control.rate_hz, sc.control.telemetry_hz,
                                        launch.duration_s or sc.duration_s))
    prepare_run_dir(run_dir, launch.config, launch.overrides)
    log.info("run directory %s; this part runs %s", run_dir, parts.describe(sc.ids))
    launch = _with_run_dir(launch, run_dir)
    with Supervisor(run_dir / "logs") as sup:
        if sc.sim.lockstep:  # the router first: every process reaches the swarm (and the clock) through it
            sup.start(router_child(launch.config, launch.overrides, sc))
            wait_for_router(sc, sup)
        spec = session_spec_for(sc.zenoh, role="launcher", launcher=parts.coordinator, mode=launch.zenoh_mode,
                                connect=launch.zenoh_connect)
        with open_session(spec) as session:
            outcome = (_coordinate if parts.coordinator else _follow)(launch, stop, out, session, sup)
    mine = parts.agent_ids(sc.ids)
    if not mine and not parts.whole:
        _await_records(sc, run_dir)
    ids = mine if mine or parts.whole else _recorded_ids(sc, run_dir)
    summary = summarise(sc, run_dir, outcome.t0, extra={**outcome.extra, "part": parts.describe(sc.ids)},
                        agent_ids=ids, stopped=outcome.failure)
    out.write(format_table(summary) + "\n")
    out.write(f"run directory: {run_dir}\n")
    if launch.json_summary:
        sys.stdout.write(json.dumps({**summary, "run_dir": str(run_dir)}) + "\n")
    (run_dir / "meta.json").write_text(json.dumps({"t0_wall": outcome.t0, "config": launch.config,
                                                   "overrides": list(launch.overrides)}))
    _companion(run_dir, ids)
    export_run_mcap(run_dir)
    mark_latest(run_dir)
    if outcome.code:
        return outcome.code
    return 0 if summary["passed"] else 1


def _companion(run_dir: Path, ids: tuple[int, ...]) -> None:
    """agents.npz beside the agents' CSVs: the run's records in the one format that reads at any size."""
    try:
        write_companion(run_dir, ids)
    except (OSError, ValueError) as exc:  # a full disk, a CSV that does not read: the CSVs are still there
        log.warning("%s: no agents.npz written: %s", run_dir, exc)


def _with_run_dir(launch: Launch, run_dir: Path) -> Launch:
    return Launch(**{**{k: getattr(launch, k) for k in Launch.__dataclass_fields__}, "run_dir": run_dir})


def _await_records(sc: Scenario, run_dir: Path) -> None:
    """Agents this part did not start, writing into its run directory (the by-hand recipe with one --run-dir),
    finish their records after they landed: wait for each one's facts file (bounded)."""
    deadline = time.monotonic() + RECORDS_WAIT_S
    while time.monotonic() < deadline:
        writing = [i for i in sc.ids if (run_dir / f"agent_{i}.csv").exists() and
                   not (run_dir / f"agent_{i}.json").exists()]
        if not writing:
            return
        time.sleep(0.1)
    log.warning("agents %s did not finish their records in %s within %.0f s", writing, run_dir, RECORDS_WAIT_S)


def _recorded_ids(sc: Scenario, run_dir: Path) -> tuple[int, ...]:
    """The agents whose records are in the run directory (a coordinator alone reports on the agents that wrote
    beside it: the by-hand recipe with one --run-dir)."""
    return tuple(i for i in sc.ids if (run_dir / f"agent_{i}.json").exists() or (run_dir / f"agent_{i}.csv").exists())


def _children(launch: Launch, run_dir: Path) -> list:
    """This part's children: the simulated vehicles of its agents (none for external ones), the relay, the leader,
    the agents."""
    sc, parts = launch.scenario, launch.parts
    ids = parts.agent_ids(sc.ids)
    agent_links = ({p.agent_id: agent_connection(p) for p in relay_ports(sc) if p.agent_id in ids}
                   if sc.links.mavlink_active else None)
    for line in sc.links.describe(sc.ids):
        log.info("emulated link: %s", line)
    groups: list[tuple[int, ...]] = []
    if sc.sim.vehicles == "simulated":
        groups = vehicle_groups(ids, sc.sim.vehicles_per_process, lockstep=sc.sim.lockstep)
    else:
        log.info("flying %d vehicles gcs up did not start (sim.vehicles: external): %s", len(ids),
                 ", ".join(f"{i} at {sc.agent(i).link.connection or 'PX4 SITL ports'}" for i in ids))
    crowded = None if sc.sim.lockstep else crowding(len(ids), sc.sim.agents_per_process, os.cpu_count() or 1)
    if crowded:
        log.warning("%s", crowded)
    log.info("hosting: %s", _hosting_of(launch))
    zenoh = (("--zenoh-mode", launch.zenoh_mode) if launch.zenoh_mode else ()) + tuple(
        x for e in launch.zenoh_connect for x in ("--zenoh-connect", e))
    return swarm_commands(launch.config, launch.overrides, ids, run_dir, agent_links, groups,
                          sc.sim.agents_per_process, all_ids=sc.ids, leader=parts.leader, zenoh=zenoh,
                          lockstep=sc.sim.lockstep)


def _coordinate(launch: Launch, stop: StopFlag, out, session, sup: Supervisor) -> Outcome:
    """Start this part's children and run the swarm's flight, from the preflight gate to the last landing."""
    sc = launch.scenario
    duration = launch.duration_s if launch.duration_s is not None else sc.duration_s
    run_dir = launch.run_dir or default_run_dir(sc)
    monitor = Monitor(session, sc)
    monitor.hosting = _hosting_of(launch)
    topology = TopologyService(session, sc)
    broadcast = StageBroadcast(session, sc)
    flight = Flight(ids=sc.ids, spawn_z={a.id: a.spawn_m[2] for a in sc.agents}, start=sc.start, duration_s=duration,
                    land_wait_s=sc.control.land_timeout_s + SHUTDOWN_MARGIN_S, on_loss=sc.supervision.on_loss)
    schedule = list(sc.topology_schedule)
    repaired: set[int] = set()
    coordinator: Coordinator | None = None
    departures: DepartureWatch | None = None
    clock: Clock = SystemClock()
    real_start = time.monotonic()
    lost_agents: set[str] = set()
    budget = budget_of(sc)
    landings = orphan_landings(sc)
    try:
        children = _children(launch, run_dir)
        if sc.sim.lockstep:
            members = [c.name for c in children if c.role in ("vehicle", "agent", "leader")] + [member_name("launcher")]
            coordinator = Coordinator(session, sc.swarm_id, members)
            clock = LockstepClock(session, sc.swarm_id, member_name("launcher"), sc.sim.epoch_s, stop.is_set)
            log.info("lockstep: %d members on one simulated clock", len(members))
        for child in children:
            sup.start(child)
        if coordinator is not None:  # a member that dies must not stop the clock
            departures = DepartureWatch(sup, coordinator, [m for m in members if m != member_name("launcher")])
        if isinstance(clock, LockstepClock):
            clock.join()  # until every child is up and waiting
            clock.sleep_until(clock.now() + LAUNCHER_PHASE_S)
        _start_web(launch, sup, out)
        next_status = time.monotonic()
        refusal_shown = gate_shown = False
        while not flight.done:
            now = clock.now()
            crashed, deaths = children_died(sup, flight, lost_agents, launch.config, budget)
            topology.poll()
            status = topology.status()
            if flight.stage in (Stage.LANDING, Stage.DONE):  # the swarm lands: the vehicles nobody flies too
                for line in landings.begin(lost_agents, set(status.alive["agent"]), time.monotonic()):
                    log.warning("%s", line, extra=ALWAYS)
            for line in landings.step(time.monotonic()):
                log.warning("%s", line, extra=ALWAYS)
            view = SwarmView(now=now, wall=clock.wall(), statuses=monitor.latest(), reports=monitor.reports(),
                             lost=frozenset(status.lost["agent"]), leader_alive=0 in status.alive["leader"],
                             crashed=crashed, deaths=tuple(deaths), stop=stop.signal_name if stop.is_set() else None)
            order = flight.step(view)
            for event in flight.events:
                log.log(logging.ERROR if flight.failure and event.startswith(flight.failure) else logging.INFO, "%s",
                        event)
            flight.events.clear()
            broadcast.send(order, now, view.wall)
            if flight.stage in (Stage.LANDING, Stage.DONE):
                topology.membership.shutting_down = True  # agents that landed leave: not news
            if flight.stage is Stage.FLYING and flight.t0 is not None:
                scheduled_edits(schedule, topology, view.wall - flight.t0)
                if sc.supervision.on_loss == "repin":
                    repair(topology, set(view.lost) - repaired, repaired)
            if time.monotonic() >= next_status:  # the live table is for the person watching: real time
                next_status += STATUS_PERIOD_S
                out.write(_table(monitor, view, flight, status) + "\n\n")
                out.flush()
            if flight.stage is not Stage.CHECKING and not gate_shown:  # the gate's verdict, once, as it stood
                gate_shown = True
                out.write(gate_table(sc.ids, view.reports) + "\n\n")
            if flight.code == 2 and not refusal_shown:  # the gate refused: its table, a sentence per vehicle
                refusal_shown = True
                out.write(gate_table(sc.ids, view.reports) + "\n")
                for line in refusals(sc.ids, view.reports):
                    print(f"gcs up: {line}", file=sys.stderr)
            if coordinator is not None and flight.stage in (Stage.LANDING, Stage.DONE):
                break  # in lockstep the landing order went out in simulated time; the landing runs on alone
            if coordinator is not None:  # a member of the lockstep: every step of its own costs the swarm a grant
                clock.sleep_until(now + LOCKSTEP_LOOP_PERIOD_S)
            else:
                time.sleep(LOOP_PERIOD_S) if stop.is_set() else stop.wait(LOOP_PERIOD_S)
        topology.membership.shutting_down = True
        land_wait = sc.control.land_timeout_s + SHUTDOWN_MARGIN_S
        if isinstance(clock, LockstepClock) and coordinator is not None:
            clock.close()
            sup.wait_role("agent", land_wait / max(coordinator.real_time_factor(), 0.05))
        elif flight.stage is Stage.DONE:  # landed: the agents finish on their own (a signal in their exit kills them)
            sup.wait_role("agent", AGENT_EXIT_S)
        sup.signal_role("agent")
        if not sup.wait_role("agent", land_wait):
            log.error("agents still running %.0f s after the landing order", land_wait)
        finish_landings(landings, lost_agents, set(topology.status().alive["agent"]))
        extra = _extra(sc, sup, duration, run_dir, topology, monitor, lost_agents,
                       _clock_report(coordinator, time.monotonic() - real_start))
        extra["orphan_landings"] = landings.report()
        extra["flight"] = {"stage": flight.stage.value, "failure": flight.failure, "code": flight.code}
        extra["preflight"] = {str(i): json.loads(r.encode()) for i, r in monitor.reports().items() if r is not None}
    finally:
        landings.close()
        if coordinator is not None:
            coordinator.end()  # before the router stops with the other children
        sup.stop_all()
        broadcast.close()
        topology.close()
        monitor.close()
        if departures is not None:
            departures.close()
        if coordinator is not None:
            coordinator.close()
    return Outcome(flight.t0, flight.code, flight.failure, extra)


def _follow(launch: Launch, stop: StopFlag, out, session, sup: Supervisor) -> Outcome:
    """A part that does not coordinate: its children fly as the coordinator (another part) says; it lands its own
    agents when it is stopped, and waits for them to finish."""
    sc = launch.scenario
    run_dir = launch.run_dir or default_run_dir(sc)
    monitor = Monitor(session, sc)
    monitor.hosting = _hosting_of(launch)
    start: Latest[StartSignal] = Latest(session, keys.start(sc.swarm_id), StartSignal.decode, START_MAX_BYTES)
    stage: Latest[SwarmStage] = Latest(session, keys.stage(sc.swarm_id), SwarmStage.decode, 4096)
    land = session.declare_publisher(keys.command(sc.swarm_id))
    failure, code = None, 0
    lost_agents: set[str] = set()
    budget = budget_of(sc)
    launched = time.monotonic()
    try:
        for child in _children(launch, run_dir):
            sup.start(child)
        _start_web(launch, sup, out)
        next_status = time.monotonic()
        while sup.running("agent"):
            if stop.is_set() and failure is None:
                failure, code = f"stopped by {stop.signal_name}", signal_exit_code(stop.signal_name or "")
                log.info("%s: landing the swarm", stop.signal_name)
                land.put(SwarmCommand(SwarmCommand.LAND, 1, time.time()).encode())  # every part's agents land
                sup.signal_role("agent")
            if stage.latest() is None and time.monotonic() - launched > sc.start.wait_s and failure is None:
                failure, code = (f"no coordinator spoke within {sc.start.wait_s:g} s (start.wait_s): start the part "
                                 "with the leader (gcs up --only leader,...), or gcs start", 1)
                log.error("%s; standing down", failure)
                sup.signal_role("agent")
            children_died(sup, None, lost_agents, launch.config, budget)
            if time.monotonic() >= next_status:
                next_status += STATUS_PERIOD_S
                f = start.latest()
                word = stage.latest()
                head = f"[{word.value.stage if word else 'no coordinator'}] "
                out.write(monitor.table(monitor.latest(), f.value.t0 if f else None, time.time(), head=head) + "\n\n")
                out.flush()
            time.sleep(LOOP_PERIOD_S) if stop.is_set() else stop.wait(LOOP_PERIOD_S)
        f, word = start.latest(), stage.latest()
        if word is not None and word.value.stage == "aborted" and failure is None:
            failure, code = f"the coordinator aborted the flight: {word.value.reason}", 1
        codes = {n: c for n, c in sup.returncodes().items() if n.startswith("agent")}
        if failure is None and any(c == 2 for c in codes.values()):
            failure, code = "the preflight gate refused this part's vehicles", 2
        extra = _extra(sc, sup, launch.duration_s or sc.duration_s, run_dir, None, monitor, lost_agents,
                       {"kind": "real time", "wall_s": round(time.monotonic() - launched, 3)})
        return Outcome(f.value.t0 if f else None, code, failure, extra)
    finally:
        sup.stop_all()
        start.close()
        stage.close()
        land.undeclare()
        monitor.close()


def _hosting_of(launch: Launch) -> str:
    sc, ids = launch.scenario, launch.parts.agent_ids(launch.scenario.ids)
    lockstep = sc.sim.lockstep
    vehicles = len(vehicle_groups(ids, sc.sim.vehicles_per_process, lockstep=lockstep)) \
        if sc.sim.vehicles == "simulated" else 0
    return hosting(len(ids), vehicles, len(host_groups(ids, sc.sim.agents_per_process, lockstep=lockstep)),
                   sc.sim.agents_per_process is None)


def _start_web(launch: Launch, sup: Supervisor, out) -> None:
    if launch.web is not None:  # a child like the others, but the swarm flies on if it stops
        sup.start(web_command(launch.config, launch.overrides, launch.web))
        out.write(f"web view: {launch.web.url()}\n")
    if launch.foxglove is not None:
        sup.start(foxglove_command(launch.config, launch.overrides, launch.foxglove))
        out.write(f"foxglove: ws://{launch.foxglove.address}\n")
        out.flush()


def _table(monitor: Monitor, view: SwarmView, flight: Flight, status) -> str:
    if flight.stage is Stage.CHECKING:
        return gate_table(flight.ids, view.reports)
    head = {Stage.ARMING: "arming  ", Stage.HOLDING: "HOLDING  ", Stage.LANDING: "landing  "}.get(flight.stage)
    live = status if flight.stage is not Stage.LANDING else None  # landed agents leave the bus: not lost
    return monitor.table(view.statuses, flight.t0, view.wall, live, head=head)


def _extra(sc: Scenario, sup: Supervisor, duration: float, run_dir: Path, topology: TopologyService | None,
           monitor: Monitor, lost: set[str], clock: dict) -> dict:
    agent_codes = {n: c for n, c in sup.returncodes().items() if n.startswith("agent")}
    extra = {"crashed": sorted(lost), "agent_exit_codes": agent_codes, "duration_s": duration, "run_dir": str(run_dir),
             "links": sc.links.as_dict(sc.ids), "launcher_warnings": WARNINGS.counts(),
             "dropped_status_samples": monitor.dropped, "clock": clock}
    if topology is not None:
        extra["topology"] = {"changes": topology.report(), "final": json.loads(topology.status().encode())}
    return extra


def _clock_report(coordinator: "Coordinator | None", wall_s: float) -> dict:
    if coordinator is None:
        return {"kind": "real time", "wall_s": round(wall_s, 3)}
    return {"kind": "lockstep", "sim_s": round(coordinator.sim_s, 3), "wall_s": round(wall_s, 3),
            "real_time_factor": round(coordinator.sim_s / wall_s, 3) if wall_s > 0 else None,
            "grants": coordinator.grants}
