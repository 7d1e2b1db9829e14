"""`gcs up`: a whole swarm from one scenario file, with a live status table and a run directory."""
from __future__ import annotations

import json
import logging
import os
import shutil
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from .agent.offboard import Phase
from .bus import keys
from .bus.latest import Latest
from .bus.messages import MAX_JSON_BYTES, AgentStatus, StartSignal, SwarmCommand, TopologyStatus
from .bus.session import open_session, session_spec_for
from .control.formation import formation_error
from .links.relay import agent_connection, relay_ports
from .report.summary import behind_real_time, format_table, summarise
from .launch_lockstep import router_child, wait_for_router
from .lockstep import LAUNCHER_PHASE_S, Coordinator, LockstepClock, member_name
from .runtime import WARNINGS, Clock, StopFlag, SystemClock
from .scenario.ids import id_text
from .scenario.model import Scenario
from .scenario.topology import TopologyError
from .supervisor import Supervisor, crowding, swarm_commands, vehicle_groups, web_command
from .topology.service import TopologyService
from .web.access import Listen

log = logging.getLogger(__name__)

STATUS_PERIOD_S = 1.0
LOOP_PERIOD_S = 0.01  # the launcher serves topology proposals at this period
LOCKSTEP_LOOP_PERIOD_S = 0.05  # in lockstep, in simulated time
START_REPUBLISH_S = 0.2  # t0 is re-sent this often for late joiners (an agent that rejoins)
START_TIMEOUT_S = 30.0  # from launch until every agent is in OFFBOARD
SHUTDOWN_MARGIN_S = 5.0


def default_run_dir(scenario: Scenario) -> Path:
    return Path("runs") / f"{scenario.name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


class Monitor:
    """Latest status of every agent, read from the bus (the launcher is an observer, not in the graph).
    Status samples are validated on arrival; a bad one is counted and shown, never raised."""

    def __init__(self, session, scenario: Scenario) -> None:
        self.sc = scenario
        self.subs = {a.id: Latest(session, keys.status(scenario.swarm_id, a.id), AgentStatus.decode, MAX_JSON_BYTES,
                                  direct=True)  # decoded in Zenoh's thread: no Python thread woken per status
                     for a in scenario.agents}

    def latest(self) -> dict[int, AgentStatus | None]:
        out: dict[int, AgentStatus | None] = {}
        for i, sub in self.subs.items():
            f = sub.latest()
            out[i] = f.value if f is not None else None
        return out

    @property
    def dropped(self) -> int:
        return sum(s.dropped for s in self.subs.values())

    def table(self, statuses: dict[int, AgentStatus | None], t0: float | None, now_wall: float,
              topo: TopologyStatus | None = None) -> str:
        t_rel = now_wall - t0 if t0 is not None else -1.0
        head = f"t={t_rel:6.1f}s  " if t0 is not None else "waiting for OFFBOARD  "
        rows = [head + f"{'id':>3} {'phase':>9} {'mode':>9} {'arm':>3} {'x':>7} {'y':>7} {'z':>6} {'form_m':>7} {'obs_m':>7} "
                       f"{'hz':>6} {'rtt_ms':>6} {'topo':>4}"]
        lost = set(topo.lost["agent"]) if topo else set()
        pad = " " * len(head)
        for i, st in statuses.items():
            if i in lost:
                rows.append(pad + f"{i:>3} {'LOST':>9} (agent process gone; its vehicle fails over on its own)")
                continue
            if st is None or len(st.p) != 3 or len(st.p_hat) != 3:
                rows.append(pad + f"{i:>3} {'(no status yet)':>30}")
                continue
            f = np.array(self.sc.agent(i).offset_m)
            p0 = self.sc.leader.trajectory.sample(st.t - t0 if t0 is not None else -1.0)[0]  # at the status time
            form, obs = formation_error(st.p, f, p0), formation_error(st.p_hat, f, p0)
            notes = (f" stale:{st.stale_neighbours}" if st.stale_neighbours else "") + (
                f" gains x{st.gain_scale:.2f} (delay beyond the prediction)" if st.gain_scale < 1.0 else "") + (
                f" outages:{st.outages}" if st.outages else "")
            rtt = f"{st.rtt_ms:6.1f}" if st.rtt_ms is not None else f"{'-':>6}"
            rows.append(pad + f"{i:>3} {st.phase[:9]:>9} {st.mode[:9]:>9} {('yes' if st.armed else 'no'):>3} "
                        f"{st.p[0]:7.2f} {st.p[1]:7.2f} {st.p[2]:6.2f} {form:7.3f} {obs:7.3f} {st.loop_hz:6.1f} "
                        f"{rtt} {'v' + str(st.topology_version):>4}{notes}")
        if self.dropped:
            rows.append(f"{self.dropped} malformed status sample(s) dropped")
        if t0 is not None and not self.sc.sim.lockstep:
            note = behind_real_time(flying_loop_rates(statuses, lost), self.sc.control.rate_hz)
            if note:
                rows.append(note)
        rows += warning_rows(statuses, WARNINGS.first)
        own = {k: n for k, n in WARNINGS.counts().items() if n > WARNINGS.first}
        if own:
            rows.append(f"launcher: {sum(own.values())} warnings of {len(own)} kind(s) only counted")
        rows += [f"emulated link: {line}" for line in self.sc.links.describe(self.sc.ids)]
        if topo:
            if topo.doc.forced:
                rows.append(f"WARNING: topology v{topo.doc.version} was forced: agents {topo.cut_off} cannot reach the leader")
            elif topo.cut_off_alive:
                rows.append(f"WARNING: agents {topo.cut_off_alive} have no path to the leader through live agents")
        return "\n".join(rows)


def flying_loop_rates(statuses: dict[int, AgentStatus | None], lost: set[int]) -> dict[int, float]:
    """The loop rate each flying agent last reported (not the lost ones, nor those still on the way up)."""
    return {i: st.loop_hz for i, st in statuses.items()
            if st is not None and i not in lost and st.phase == Phase.FLYING.value}


def warning_rows(statuses: dict[int, AgentStatus | None], first: int) -> list[str]:
    """A line for each set of agents whose warnings of the same kinds went beyond the `first` logged of a kind.
    The agents of one host report the host's warnings, sampled at their own status ticks: one line for them all,
    with the range of the counts."""
    floods: dict[tuple[str, ...], list[tuple[int, dict[str, int]]]] = {}
    for i, st in statuses.items():
        flood = {k: n for k, n in (st.warnings if st else {}).items() if n > first}
        if flood:
            floods.setdefault(tuple(sorted(flood)), []).append((i, flood))
    rows: list[str] = []
    for kinds, members in floods.items():
        ids = sorted(i for i, _ in members)
        totals = [sum(f.values()) for _, f in members]
        count = str(totals[0]) if min(totals) == max(totals) else f"{min(totals)}-{max(totals)}"
        top = max(members[0][1], key=members[0][1].get)
        who = f"agent {ids[0]}" if len(ids) == 1 else f"agents {id_text(ids)}"
        each = "" if len(ids) == 1 else " each"
        rows.append(f"{who}: {count} warnings{each} of {len(kinds)} kind(s), only the first {first} of each logged "
                    f"(most: {top[:70]})")
    return rows


def run_up(scenario: Scenario, config: str, overrides: tuple[str, ...], duration_s: float | None,
           run_dir: Path | None, stop: StopFlag, out=sys.stdout, web: Listen | None = None) -> int:
    duration = duration_s if duration_s is not None else scenario.duration_s
    run_dir = run_dir or default_run_dir(scenario)
    run_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(config, run_dir / "scenario.yaml")
    log.info("run directory %s", run_dir)
    lockstep = scenario.sim.lockstep
    with Supervisor(run_dir / "logs") as sup:
        if lockstep:  # the router first: every process reaches the swarm (and the clock) through it
            sup.start(router_child(config, overrides, scenario))
            wait_for_router(scenario, sup)
        with open_session(session_spec_for(scenario.zenoh, role="launcher", launcher=True)) as session:
            code, t0, extra = _fly(scenario, config, overrides, duration, run_dir, stop, out, web, session, sup)
    summary = summarise(scenario, run_dir, t0, extra=extra)
    out.write(format_table(summary) + "\n")
    out.write(f"run directory: {run_dir}\n")
    (run_dir / "meta.json").write_text(json.dumps({"t0_wall": t0, "config": config, "overrides": list(overrides)}))
    return code if summary["passed"] else 1


def _fly(scenario: Scenario, config: str, overrides: tuple[str, ...], duration: float, run_dir: Path, stop: StopFlag,
         out, web: Listen | None, session, sup: Supervisor) -> tuple[int, float | None, dict]:
    """Start the swarm, run the flight, land it: (exit code before the criteria, t0, the summary's extras).
    Flight time is the swarm's: the wall clock, or in lockstep the simulated one (the launcher is a member)."""
    t0: float | None = None
    crash: list[tuple[str, int]] = []
    lost_agents: set[str] = set()
    monitor = Monitor(session, scenario)
    topology = TopologyService(session, scenario)
    start_pub = session.declare_publisher(keys.start(scenario.swarm_id))
    schedule = list(scenario.topology_schedule)
    coordinator: Coordinator | None = None
    clock: Clock = SystemClock()
    real_start = time.monotonic()
    try:
        agent_links = ({p.agent_id: agent_connection(p) for p in relay_ports(scenario)}
                       if scenario.links.mavlink_active else None)
        for line in scenario.links.describe(scenario.ids):
            log.info("emulated link: %s", line)
        groups = vehicle_groups(scenario.ids, scenario.sim.vehicles_per_process)
        if len(groups) < scenario.n:
            log.info("%d vehicles in %d simvehicle process(es)", scenario.n, len(groups))
        crowded = None if scenario.sim.lockstep else crowding(scenario.n, scenario.sim.agents_per_process,
                                                                    os.cpu_count() or 1)
        if crowded:
            log.warning("%s", crowded)
        children = swarm_commands(config, overrides, scenario.ids, run_dir, agent_links, groups,
                                  scenario.sim.agents_per_process)
        if scenario.sim.lockstep:
            members = [c.name for c in children if c.role in ("vehicle", "agent", "leader")] + [member_name("launcher")]
            coordinator = Coordinator(session, scenario.swarm_id, members)
            clock = LockstepClock(session, scenario.swarm_id, member_name("launcher"), scenario.sim.epoch_s, stop.is_set)
            log.info("lockstep: %d members on one simulated clock", len(members))
        for child in children:
            sup.start(child)
        if isinstance(clock, LockstepClock):
            clock.join()  # until every child is up and waiting
            clock.sleep_until(clock.now() + LAUNCHER_PHASE_S)
        if web is not None:  # a child like the others, but the swarm flies on if it stops
            sup.start(web_command(config, overrides, web))
            out.write(f"web view: {web.url()}\n")
            out.flush()
        launched = clock.now()
        next_status, next_start_pub = time.monotonic(), 0.0
        while not stop.is_set():
            now = clock.now()
            # Before the synchronised start any child that dies fails the run at once (a bind error, a bad
            # key); after it, an agent may be lost and rejoined while its vehicle holds.
            crash = [(n, c) for n, c in sup.crashed() if t0 is None or not n.startswith("agent")]
            if crash:
                for name, code in crash:
                    log.error("%s exited unexpectedly (code %s); the end of its log:\n%s", name, code,
                              sup.log_tail(name))
                break
            for name, code in sup.crashed():
                if name not in lost_agents:
                    lost_agents.add(name)
                    if coordinator is not None:
                        coordinator.leave(name)
                    which = name.split("-", 1)[1]
                    log.error("%s exited with code %s; its vehicle fails over on its own. Rejoin with: "
                              "gcs agent --config %s %s %s", name, code, config,
                              "--ids" if name.startswith("agents-") else "--id", which)
            topology.poll()
            statuses = monitor.latest()
            if t0 is None:
                if all(s is not None and s.phase == Phase.FLYING.value for s in statuses.values()):
                    t0 = clock.wall()
                    start_pub.put(StartSignal(t0).encode())
                    log.info("every agent is in OFFBOARD: synchronised start")
                elif now - launched > START_TIMEOUT_S:
                    log.error("not every agent reached OFFBOARD within %.0f s", START_TIMEOUT_S)
                    break
            else:
                flight = clock.wall() - t0
                if flight >= duration:
                    break
                if now >= next_start_pub:  # late joiners (and lost samples) still learn t0
                    next_start_pub = now + START_REPUBLISH_S
                    start_pub.put(StartSignal(t0).encode())
                while schedule and flight >= schedule[0].at_s:
                    change = schedule.pop(0)
                    try:
                        topology.publish_edit(change.edit, change.force)
                    except TopologyError as exc:  # checked at load time; a refusal here is a bug
                        log.error("scheduled topology change at %.1f s refused: %s", change.at_s, exc)
            if time.monotonic() >= next_status:  # the live table is for the person watching: real time
                next_status += STATUS_PERIOD_S
                out.write(monitor.table(statuses, t0, clock.wall(), topology.status()) + "\n\n")
                out.flush()
            if coordinator is not None:  # a member of the lockstep: every step of its own costs the swarm a grant
                clock.sleep_until(now + LOCKSTEP_LOOP_PERIOD_S)
            else:
                stop.wait(LOOP_PERIOD_S)
        if stop.is_set():
            log.info("%s: landing the swarm", stop.signal_name)
        land_wait = scenario.control.land_timeout_s + SHUTDOWN_MARGIN_S
        topology.membership.shutting_down = True
        if isinstance(clock, LockstepClock) and coordinator is not None:
            # the landing order in simulated time (a signal would arrive at whichever step it happens to), then
            # the landing runs on without the launcher's steps
            if not stop.is_set():
                land = session.declare_publisher(keys.command(scenario.swarm_id))
                land.put(SwarmCommand(SwarmCommand.LAND, 1, clock.wall()).encode())
                land.undeclare()
            clock.close()
            sup.wait_role("agent", land_wait / max(coordinator.real_time_factor(), 0.05))
        sup.signal_role("agent")
        if not sup.wait_role("agent", land_wait / (coordinator.real_time_factor() if coordinator else 1.0)):
            log.error("agents still running %.0f s after the landing request", land_wait)
        agent_codes = {n: c for n, c in sup.returncodes().items() if n.startswith("agent")}
        extra = {
            "crashed": [n for n, _ in crash] + sorted(lost_agents), "agent_exit_codes": agent_codes,
            "duration_s": duration, "run_dir": str(run_dir),
            "topology": {"changes": topology.report(), "final": json.loads(topology.status().encode())},
            "links": scenario.links.as_dict(scenario.ids), "launcher_warnings": WARNINGS.counts(),
            "dropped_status_samples": monitor.dropped,
            "clock": _clock_report(coordinator, time.monotonic() - real_start)}
    finally:
        sup.stop_all()
        start_pub.undeclare()
        topology.close()
        if coordinator is not None:
            coordinator.close()
    code = 0 if not crash and not lost_agents and not stop.is_set() else 1
    return code, t0, extra


def _clock_report(coordinator: "Coordinator | None", wall_s: float) -> dict:
    if coordinator is None:
        return {"kind": "real time", "wall_s": round(wall_s, 3)}
    return {"kind": "lockstep", "sim_s": round(coordinator.sim_s, 3), "wall_s": round(wall_s, 3),
            "real_time_factor": round(coordinator.sim_s / wall_s, 3) if wall_s > 0 else None,
            "grants": coordinator.grants}
