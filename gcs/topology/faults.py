"""What the launcher does about faults in flight: children that die (restarted by `supervision.restart` within its
budget, else left dead, each death said as systemd says it and never rate-limited, and the vehicle of an agent
left dead landed over its own link, `orphan_landing`), agents lost to the graph (`supervision.on_loss: repin`: a
new topology version, `gcs.topology.repair`), and the scenario's scheduled topology changes."""
from __future__ import annotations

import logging
import time

from gcs.runtime import ALWAYS
from gcs.scenario.model import Scenario
from gcs.scenario.topology import TopologyError
from gcs.supervisor import RestartBudget, Supervisor

from .flight import Flight, Stage
from .orphan_landing import OrphanLandings
from .repair import repair_edit
from .service import TopologyService

log = logging.getLogger("gcs.launcher")
ORPHAN_LANDING_MARGIN_S = 10.0  # beyond control.land_timeout_s: the vehicle first holds, then descends


def budget_of(sc: Scenario) -> RestartBudget | None:
    su = sc.supervision
    return RestartBudget(su.max_restarts, su.window_s) if su.restart == "on-failure" and not sc.sim.lockstep else None


def children_died(sup: Supervisor, flight: Flight | None, lost: set[str], config: str,
             budget: RestartBudget | None = None) -> tuple[tuple[str, ...], list[str]]:
    """Children that died: (those fatal to the flight, a sentence per death in flight). Before the start every
    death fails the flight; after it a dead agent or leader is started again while `budget` allows (its vehicle
    holds meanwhile, and the agent rejoins), else it stays dead and the swarm flies on without it."""
    started = flight is not None and flight.t0 is not None
    landing = flight is not None and flight.stage in (Stage.LANDING, Stage.DONE)
    fatal, deaths = [], []
    for name, code in sup.crashed():
        if name.startswith("agent") and code == 0:
            sup.expected_exit.add(name)  # it landed its vehicle and finished: its work is done
            continue
        if name in lost:
            continue
        how = f"{name} {sup.death(name)}"
        if not started and flight is not None or not (name.startswith("agent") or name == "leader"):
            lost.add(name)
            log.error("%s; the end of its log:\n%s", how, sup.log_tail(name), extra=ALWAYS)
            fatal.append(name)
            continue
        deaths.append(how)
        n = budget.take(name, time.monotonic()) if budget is not None and not landing else None
        if n is not None:
            log.error("%s; restarting it (restart %d of %d within %g s)", how, n, budget.max_restarts,
                      budget.window_s, extra=ALWAYS)
            sup.restart(name)
            continue
        lost.add(name)
        which = name.split("-", 1)[1] if "-" in name else ""
        rejoin = (f"gcs agent {config} {'--ids' if name.startswith('agents-') else '--id'} {which}"
                  if name.startswith("agent") else f"gcs leader {config}")
        log.error("%s; not restarted%s. Its vehicle fails over on its own; rejoin with: %s", how,
                  "" if budget is None else f" (supervision: {budget.max_restarts} restarts within {budget.window_s:g} s"
                  " used, or restart: never)", rejoin, extra=ALWAYS)
    return tuple(fatal), deaths


def repair(topology: TopologyService, lost: set[int], repaired: set[int]) -> None:
    """supervision.on_loss: repin: a new topology version around agents lost in flight (`gcs.topology.repair`)."""
    if not lost:
        return
    repaired |= lost
    edit = repair_edit(topology.doc, lost)
    if edit is None:
        return
    try:
        change = topology.publish_edit(edit, force=False)
    except TopologyError:
        change = topology.publish_edit(edit, force=True)  # the lost agent itself unreachable: the others are not
    log.warning("agent(s) %s lost: topology v%d cuts %s from them and pins %s to the leader", sorted(lost),
                change.version, [r for r, _ in edit["cut"]], edit["leader"], extra=ALWAYS)


def scheduled_edits(schedule: list, topology: TopologyService, flown: float) -> None:
    while schedule and flown >= schedule[0].at_s:
        change = schedule.pop(0)
        try:
            topology.publish_edit(change.edit, change.force)
        except TopologyError as exc:  # checked at load time; a refusal here is a bug
            log.error("scheduled topology change at %.1f s refused: %s", change.at_s, exc)


def orphan_landings(sc: Scenario) -> OrphanLandings:
    """The landings of vehicles whose agents are left dead; the launcher cannot sign nor keep a lockstep's time."""
    why_not = ("its links are signed (mavlink.signing)" if sc.mavlink.signing.enabled else
               "the swarm runs in lockstep" if sc.sim.lockstep else None)
    return OrphanLandings(sc.endpoints, sc.control.land_timeout_s + ORPHAN_LANDING_MARGIN_S, why_not)


def finish_landings(landings: OrphanLandings, lost: set[str], alive: set[int], poll_s: float = 0.05) -> None:
    """After the flight: the vehicles of agents left dead (`lost` child names, but for agents `alive` again) are
    landed, and every landing under way is followed to its end (each has its own timeout)."""
    for line in landings.begin(lost, alive, time.monotonic()):
        log.warning("%s", line, extra=ALWAYS)
    while landings.active:
        for line in landings.step(time.monotonic()):
            log.warning("%s", line, extra=ALWAYS)
        time.sleep(poll_s)
