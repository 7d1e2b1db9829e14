"""One agent's control loop: its vehicle over MAVLink, its neighbours over the bus, the paper in between.

Each tick (default 100 Hz): the latest vehicle state (swarm ENU), the fresh in-neighbour estimates and,
if pinned (b_i > 0), the leader; the observer (eq. 8) and the position TSMC (eqs. 13-15, 19); the
SET_ATTITUDE_TARGET; the estimate for the out-neighbours; one CSV row. The parts each do one job:
`VehicleView` decodes, `VehicleClient` encodes, `OffboardSequencer` runs PX4's handshake,
`NeighbourTable` keeps the neighbour bookkeeping, `Pacer` the deadlines, `AgentReports` the records and
status lines.
"""
from __future__ import annotations

import json
import logging
from dataclasses import replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from gcs.bus.messages import Estimate
from gcs.control.formation import FormationParams, Setpoint
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.runtime import WARNINGS, Clock
from gcs.scenario.model import AgentSpec, Scenario
from gcs.scenario.records import AgentRow
from gcs.scenario.topology import TopologyDoc

from .batch import LawInputs, LawOutputs, PendingTick, solve
from .compensator import Compensator
from .gate import GateNeeds
from .neighbours import NeighbourTable
from .offboard import WAITING, OffboardSequencer, Phase, apply_swarm_command
from .pacer import Pacer
from .ports import SwarmBus, VehicleLink
from .prearm import PreArm
from .reporting import STATUS_EVERY_TICKS, AgentReports, Recorder, StatusSnapshot
from .safety import HOLD_AFTER_S, SetpointGuard, check_limits, hover_thrust_update, watch_link
from .vehicle_client import VehicleClient
from .vehicle_view import VehicleView

if TYPE_CHECKING:
    from .outbox import SetpointOutbox

log = logging.getLogger(__name__)

RATE_MATCH_TOL_HZ = 1e-9
VEHICLE_LINK_TIMEOUT_S = 3.0  # no vehicle HEARTBEAT for this long: the vehicle-link token is dropped
NO_SETPOINT = (np.full(3, np.nan), float("nan"))


class Steered(NamedTuple):
    """What a tick steered with, for its record: the estimate that drove the law and the setpoint sent."""

    p_hat: np.ndarray
    eta_d: np.ndarray
    thrust: float


class Agent:
    def __init__(self, *, scenario: Scenario, spec: AgentSpec, link: VehicleLink, bus: SwarmBus, recorder: Recorder,
                 clock: Clock) -> None:
        """`spec`: this agent's resolved section of `scenario` (`scenario.agent(id)`, looked up once by the builder)."""
        self.sc, self.spec, self.id, self.clock = scenario, spec, spec.id, clock
        self.link, self.bus = link, bus
        c = scenario.control
        self.params = FormationParams(self.spec.vehicle.model, c.observer, c.position_gains, c.limits, c.yaw_rad,
                                      1.0 / c.rate_hz, c.observer_order, c.feedforward)
        self.offset = np.array(self.spec.offset_m)
        home = scenario.home
        self.view = VehicleView(origin_enu_m=np.array(self.spec.spawn_m), component_id=link.target_component,
                                frame=c.frame, reference=(home.lat_deg, home.lon_deg, home.alt_m))
        self.client = VehicleClient(link, clock.now())
        self.seq = OffboardSequencer(prestream_s=c.offboard_prestream_s, land_timeout_s=c.land_timeout_s,
                                     resume=c.resume)
        self.prearm = PreArm.of(GateNeeds.of(scenario, self.spec, link.target_system, link.target_component),
                                scenario.preflight.timeout_s, start_hint=f"gcs start {scenario.source}")
        self.waiting_ticks = 0
        self.comp = Compensator.for_vehicle(c.delay_compensation, self.spec.vehicle, self.params.dt)
        self.neighbours = NeighbourTable({}, c.neighbour_timeout_s)
        self.pacer = Pacer(self.params.dt, phase_lock=abs(c.telemetry_hz - c.rate_hz) <= RATE_MATCH_TOL_HZ)
        self.report = AgentReports(agent_id=spec.id, recorder=recorder, snapshot=self.status_snapshot,
                                   publish=bus.publish_status)
        self.guard = SetpointGuard((np.array([0.0, 0.0, c.yaw_rad]), c.limits.min_thrust_fraction))
        self.p_hat, self.v_hat, self.a_hat = np.zeros(3), np.zeros(3), np.zeros(3)
        self.tx_seq = 0
        self.t0_wall: float | None = None
        self.engaged_wall: float | None = None
        self.hover_estimate: float | None = None
        self.b_i = 0.0
        self.topo = TopologyDoc(0, scenario.topology)  # until the launcher's arrives
        self.apply_topology(self.topo)

    # -- topology: applied at a tick boundary -----------------------------------------------------
    def apply_topology(self, doc: TopologyDoc) -> None:
        """Switch graph: re-declare subscriptions, take new gains, acknowledge."""
        self.topo = doc
        self.neighbours.set_weights(doc.in_neighbours(self.id))
        self.b_i = doc.graph.pin(self.id)
        self.params = replace(self.params, observer=doc.observer_gains.get(self.id, self.sc.control.observer))
        self.bus.set_neighbours(set(self.neighbours.weights), self.b_i > 0)
        if doc.version > 0:
            self.bus.publish_ack(doc.version)
            log.info("applied topology v%d: hears %s%s", doc.version, sorted(self.neighbours.weights) or "nobody",
                     " and the leader" if self.b_i > 0 else "")

    def offer_topology(self, doc: TopologyDoc | None) -> None:
        """A newer valid document (decoded and validated on arrival, see TopologyReader) is applied now."""
        if doc is not None and doc.version > self.topo.version:
            self.apply_topology(doc)

    # -- input ------------------------------------------------------------------------------------
    def serve(self, until: float) -> None:
        """Wait (at most until `until`) for MAVLink input, and decode whatever is waiting."""
        timeout = until - self.clock.now()
        if timeout > 0:  # a host has waited once for all its agents: no select per agent
            self.link.wait(timeout)
        now = self.clock.now()
        for msg in self.link.poll():
            self.view.handle(msg, now)

    def _leader(self, now: float, wall: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, bool]:
        f = self.bus.leader_state() if self.b_i > 0 else None
        if f is None or now - f.seen_at > self.sc.control.neighbour_timeout_s:
            return np.zeros(3), np.zeros(3), np.zeros(3), 0.0, False
        return *self.comp.leader(f.value, wall), f.value.u, self.b_i, True  # p0, v0 carried along u0 (eq. 5)

    # -- the control tick: prepare (inputs), the law (eqs. 8, 13-15, 19), complete (outputs) ----------------
    def tick(self, now: float, period_ms: float) -> None:
        pending = self.prepare(now, period_ms)
        if pending is not None:
            self.complete(pending, solve(pending.law))
        self.report.deferred.run()

    def complete(self, t: "PendingTick", out: LawOutputs) -> None:
        """The law's outputs: the observer advances, the setpoint goes, the estimate and the record follow."""
        self.publish(t, self.steer(t, out))

    def prepare(self, now: float, period_ms: float, drained: bool = False) -> "PendingTick | None":
        """Everything up to the law: input, handshake, neighbours, leader, the prediction. None: no state yet.
        `drained`: this tick's MAVLink input is in already (a host's `HostIntake`)."""
        if not drained:
            self.serve(now)
        self.client.send_periodic(now, self.view)  # HEARTBEAT, TIMESYNC, stream requests awaiting their ACK
        if self.t0_wall is None:
            self.t0_wall = self.bus.start_time()
        self.offer_topology(self.bus.topology_update())
        apply_swarm_command(self.seq, self.bus.command(), now)
        v = self.view
        self.bus.set_vehicle_alive(v.heartbeat_at is not None and now - v.heartbeat_at < VEHICLE_LINK_TIMEOUT_S)
        if self.seq.phase in WAITING:  # the preflight gate, then the coordinator's order: no setpoint yet
            self.prearm.step(now, self.clock.wall(), self.seq, v, self.client, self.bus)
            self.waiting_ticks += 1
            if self.waiting_ticks % STATUS_EVERY_TICKS == 0:
                self.report.publish_now(self.clock.wall())
        if v.p is None or v.v is None or self.seq.phase in WAITING:
            if not v.armed:  # a stand-down before anything armed ends here (LANDING -> DONE)
                for cmd in self.seq.update(now, v):
                    self.client.command(cmd)
            return None
        link_ok = watch_link(self.seq, v, now)
        for cmd in self.seq.update(now, v, link_ok):
            self.client.command(cmd)
        engaged, wall = self._engaged(), self.clock.wall()
        nbr, events = self.neighbours.inputs(now, self.bus.neighbour_estimates(), self.bus.lost(), self.seq.engaged)
        for line in events:
            log.warning("%s", line)
        p0, v0, u0, b, leader_fresh = self._leader(now, wall)
        uplink = self._uplink_delay()
        own = self.comp.own_state(v.p, v.v, v.sample_time, now, uplink)  # the state when this setpoint acts
        params = self.params if own.gain_scale >= 1.0 else replace(
            self.params, position_gains=self.comp.scaled(self.params.position_gains, own.gain_scale))
        law = LawInputs(p=own.p, v=own.v, p_hat=self.p_hat, v_hat=self.v_hat, a_hat=self.a_hat, offset=self.offset,
                        nbr=nbr, now_wall=wall, extrapolation=self.comp.extrapolation, b=b, p0=p0, v0=v0, u0=u0,
                        engaged=self.engaged_wall is not None, lead_s=own.lead_s, params=params)
        return PendingTick(now=now, period_ms=period_ms, wall=wall, engaged=engaged, leader_fresh=leader_fresh,
                           gain_scale=own.gain_scale, n_fresh=nbr.n_fresh, law=law)

    def steer(self, t: "PendingTick", out: LawOutputs, outbox: "SetpointOutbox | None" = None) -> Steered:
        """The observer advances and the setpoint goes (to a host's `outbox`, sent with the others' before any
        estimate is published)."""
        now = t.now
        p_hat_now = self.p_hat
        # the estimate at this tick drove the law (eq. 13); the observer has advanced one period (eq. 8)
        self.p_hat, self.v_hat, self.a_hat = out.p_hat, out.v_hat, out.a_hat
        if t.engaged:
            check_limits(self.seq, self.spec.safety, self.view, now)
        eta_d, thrust = self._send_setpoint(now, out.setpoint, t.engaged, outbox)
        return Steered(p_hat=p_hat_now, eta_d=eta_d, thrust=thrust)

    def publish(self, t: "PendingTick", steered: Steered) -> None:
        """After the setpoint: the estimate for the out-neighbours, the record and the status line."""
        now, wall, v = t.now, t.wall, self.view
        p_hat_now, eta_d, thrust = steered.p_hat, steered.eta_d, steered.thrust
        age_s = self._state_age(now)
        self.tx_seq += 1
        # the estimate has advanced one period: it is stamped with the time it is valid for
        self.bus.publish_estimate(Estimate(self.tx_seq, wall + self.params.dt, self.p_hat, self.v_hat, self.offset,
                                           self.a_hat))
        self.report.after_tick(tick_number=self.tx_seq, t_wall=wall, gain_scale=t.gain_scale, row=AgentRow(
            t_wall=wall, t_state=wall - age_s, phase=self.seq.phase.value, mode=v.mode.name if v.mode else "",
            armed=v.armed, engaged=t.engaged, p=v.p, v=v.v, p_hat=p_hat_now, v_hat=self.v_hat, eta=v.eta,
            eta_d=eta_d, thrust=thrust, state_age_ms=age_s * 1e3, period_ms=t.period_ms, n_neighbours_fresh=t.n_fresh,
            leader_fresh=t.leader_fresh))

    def _uplink_delay(self) -> float:
        """Half the median TIMESYNC round trip: how long a setpoint takes to reach the vehicle."""
        return 0.5 * (self.view.timesync.rtt_s or 0.0)

    def _state_age(self, now: float) -> float:
        """Since the vehicle took the sample (TIMESYNC), or since it arrived before the clocks are synced."""
        v = self.view
        sample = v.sample_time if v.sample_time is not None else v.state_at
        return now - sample if sample is not None else float("nan")

    def _engaged(self) -> bool:
        """Formation control runs from the synchronised start, once the vehicle is in OFFBOARD."""
        if self.engaged_wall is None and self.seq.engaged and self.t0_wall is not None:
            self.engaged_wall = self.clock.wall()
            log.info("OFFBOARD and synchronised start: formation control engaged, observer starts at own position")
        return self.engaged_wall is not None and self.seq.engaged

    def _send_setpoint(self, now: float, sp: Setpoint, engaged: bool, outbox: "SetpointOutbox | None" = None
                       ) -> tuple[np.ndarray, float]:
        """Stream the setpoint while the sequencer wants it; returns what was sent (NaN: nothing)."""
        if not self.seq.streaming:
            return NO_SETPOINT
        v = self.view
        # Until the synchronised start a landed vehicle idles, level, at minimum thrust; one already
        # in the air (an agent that rejoins) is held by the same law with the observer frozen.
        if not engaged and v.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND:
            eta_d, thrust = self.guard.fallback
        else:
            eta_d, thrust = sp.eta_d, float(sp.thrust)
        sent = self.guard.check(now, eta_d, thrust)  # never a non-finite setpoint
        if sent.bad_s > HOLD_AFTER_S:
            self.seq.request_safety(now, Px4Mode.HOLD, f"no valid setpoint for {sent.bad_s:.2f} s")
        eta_d, thrust = sent.eta_d, sent.thrust
        self.client.setpoint(now, sent.q, thrust, outbox)
        self.comp.sent(now, self._uplink_delay(), sp.force_n, v.v)
        self.report.stats.state_age_ms.append(self._state_age(now) * 1000.0)
        if engaged:
            self.hover_estimate = hover_thrust_update(self.hover_estimate, thrust, v.v, v.eta)
        return eta_d, thrust

    @property
    def dropped(self) -> int:
        return self.link.counters.dropped + self.bus.dropped

    # -- the loop's bookkeeping (the loop is AgentHost's, for one agent or several) -----------------
    def begin(self, now: float, last_tick: float | None, stopping: bool) -> float:
        """A tick's bookkeeping before its input (the period, a landing asked for); the period in ms."""
        period_ms = (now - last_tick) * 1000.0 if last_tick is not None else np.nan
        if last_tick is not None:
            self.report.stats.periods_ms.append(period_ms)
        if stopping and self.seq.phase not in (Phase.LANDING, Phase.DONE, Phase.FAILED):
            log.info("landing (stop requested or end of run)")
            self.seq.request_land(now)
        return period_ms

    @property
    def done(self) -> bool:
        return self.seq.phase in (Phase.DONE, Phase.FAILED)

    def finish(self) -> int:
        """0: landed and disarmed; 1: the flight failed; 2: the preflight gate refused the vehicle."""
        self.report.deferred.drain()  # every record and status line of the flight, then the last status
        self.report.publish_now(self.clock.wall())
        if self.seq.refused:
            return 2
        return 0 if self.seq.phase is Phase.DONE else 1

    # -- what it reports ---------------------------------------------------------------------------
    def status_snapshot(self) -> StatusSnapshot:
        v = self.view
        return StatusSnapshot(
            tx_seq=self.tx_seq, phase=self.seq.phase.value, mode=v.mode.name if v.mode else "?", armed=v.armed,
            p=[float(x) for x in v.p] if v.p is not None else [], v=[float(x) for x in v.v] if v.v is not None else [],
            p_hat=[float(x) for x in self.p_hat], engaged_wall=self.engaged_wall,
            stale_neighbours=self.neighbours.reported, dropped=self.dropped, topology_version=self.topo.version,
            rtt_s=v.timesync.rtt_s, outages=len(self.seq.outages), failure=self.seq.failure,
            vehicle_said=v.recent_warning(self.clock.now()),
            gate=self.prearm.report.verdict if self.prearm.report is not None else "")

    def facts(self) -> dict:
        """The run facts of agent_<i>.json."""
        to_wall = self.clock.wall() - self.clock.now()
        t0 = self.t0_wall or 0.0
        outages = [{k: (None if t is None else round(t + to_wall - t0, 3)) for k, t in vars(o).items()}
                   for o in self.seq.outages]  # seconds since the synchronised start
        v, counters = self.view, self.link.counters
        return {
            "id": self.id, "engaged_wall": self.engaged_wall, "t0_wall": self.t0_wall,
            "final_phase": self.seq.phase.value, "failure": self.seq.failure, "dropped_messages": self.dropped,
            "preflight": json.loads(self.prearm.report.encode()) if self.prearm.report is not None else None,
            "stale_neighbour_events": self.neighbours.events, "late_ticks": self.pacer.late_ticks,
            "skipped_ticks": self.pacer.skipped_ticks, "mavlink": counters.as_dict(),
            "hover_thrust_configured": self.spec.vehicle.model.hover_thrust,
            "hover_thrust_estimate": self.hover_estimate, **self.report.stats.summary(),
            **v.timesync.summary(), **self.comp.summary(),
            "telemetry_loss": counters.sequence.loss, "setpoint_loss": v.uplink_loss,
            "stale_samples": v.stale_samples, "outages": outages,
            "stream_request_retries": self.client.request_retries,
            "stream_requests_pending": self.client.requests_pending,
            "warnings": WARNINGS.counts(), "setpoints_refused": self.guard.refused,
        }

