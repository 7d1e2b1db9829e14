"""The sections that say how a swarm is run rather than what it flies: `sim` (how gcs up hosts it, which
vehicles), `preflight` (the gate before anything arms), `start` (the coordinated start and its watch) and
`supervision` (restarts of dead children, the graph's repair around a lost agent)."""
from __future__ import annotations

from .model import (
    LOSS_POLICIES,
    RESTART_POLICIES,
    START_FAILURE_POLICIES,
    VEHICLE_SOURCES,
    PreflightSpec,
    SimSpec,
    StartSpec,
    SupervisionSpec,
)
from .reader import Node, boolean


def _per_process(sn: Node, key: str, what: str) -> int | None:
    """`auto` (None: the launcher chooses from the swarm's size) or a whole number >= 1."""
    raw = sn.raw(key, "auto")
    per = None if raw == "auto" else raw
    if per is not None and (isinstance(per, bool) or not isinstance(per, int) or per < 1):
        sn.fail(f"expected auto or a whole number of {what} >= 1, got {raw!r}", key)
    return per


def sim(sn: Node) -> SimSpec:
    spec = SimSpec(vehicles=sn.string("vehicles", "simulated", VEHICLE_SOURCES),
                   vehicles_per_process=_per_process(sn, "vehicles_per_process", "vehicles"),
                   agents_per_process=_per_process(sn, "agents_per_process", "agents"),
                   lockstep=boolean(sn, "lockstep", False), epoch_s=sn.number("epoch_s", 0.0, min_value=0),
                   compiled_physics=boolean(sn, "compiled_physics", True))
    sn.finish()
    return spec


def preflight(pn: Node) -> PreflightSpec:
    d = PreflightSpec()
    spec = PreflightSpec(
        timeout_s=pn.number("timeout_s", d.timeout_s, positive=True),
        min_position_rate_hz=pn.number("min_position_rate_hz", d.min_position_rate_hz, min_value=0),
        min_battery=pn.number("min_battery", d.min_battery, min_value=0),
        hover_thrust_tolerance=pn.number("hover_thrust_tolerance", d.hover_thrust_tolerance, positive=True),
    )
    if spec.min_battery > 1:
        pn.fail(f"expected a fraction of a full charge in [0, 1], got {spec.min_battery}", "min_battery")
    pn.finish()
    return spec


def start(sn: Node) -> StartSpec:
    d = StartSpec()
    spec = StartSpec(
        wait_s=sn.number("wait_s", d.wait_s, positive=True),
        engage_timeout_s=sn.number("engage_timeout_s", d.engage_timeout_s, positive=True),
        airborne_within_s=sn.number("airborne_within_s", d.airborne_within_s, positive=True),
        airborne_min_m=sn.number("airborne_min_m", d.airborne_min_m, min_value=0),
        on_failure=sn.string("on_failure", d.on_failure, START_FAILURE_POLICIES),
    )
    sn.finish()
    return spec


def supervision(sn: Node) -> SupervisionSpec:
    d = SupervisionSpec()
    spec = SupervisionSpec(
        restart=sn.string("restart", d.restart, RESTART_POLICIES),
        max_restarts=sn.integer("max_restarts", d.max_restarts, min_value=0, max_value=100),
        window_s=sn.number("window_s", d.window_s, positive=True),
        on_loss=sn.string("on_loss", d.on_loss, LOSS_POLICIES),
    )
    sn.finish()
    return spec
