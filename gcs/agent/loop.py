"""The agent process: MAVLink link + Zenoh bus + formation controller, on one deadline loop.

Each tick (default 100 Hz): take the latest vehicle state (LOCAL_POSITION_NED -> swarm ENU), the
latest in-neighbour estimates and, if pinned (b_i > 0), the leader; step the observer and the
position TSMC; send SET_ATTITUDE_TARGET; publish the estimate. The tick phase is locked to the
vehicle's position telemetry so the state used is fresh (low state-to-setpoint latency).
"""
from __future__ import annotations

import logging
import select
import time
from collections import deque
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np

from gcs.bus.agent_bus import AgentBus
from gcs.bus.messages import AgentStatus, Estimate, LeaderState
from gcs.bus.session import open_session, session_spec_for
from gcs.control.formation import FormationParams, formation_tick
from gcs.control.frames import euler_to_quat, quat_enu_flu_to_ned_frd
from gcs.mavlink.link import MavlinkLink
from gcs.mavlink.px4 import (
    ATTITUDE_THRUST_TYPE_MASK,
    GCS_SYSTEM_ID,
    MAV_COMP_ID_MISSIONPLANNER,
    MESSAGE_INTERVAL_DISABLE_US,
    Px4Mode,
    mavlink2,
    vehicle_endpoints,
)
from gcs.mavlink.signing import load_key
from gcs.mavlink.transport import Endpoint, parse_endpoint
from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario
from gcs.topology.document import TopologyDoc, TopologyError

from .offboard import Command, OffboardSequencer, Phase
from .recorder import Recorder
from .safety import breach, hover_thrust_update
from .vehicle_view import VehicleView

log = logging.getLogger(__name__)

HEARTBEAT_PERIOD_S = 1.0
STATUS_EVERY_TICKS = 10
# The tick is deadline scheduled (next_t += dt) and fires on the first fresh telemetry sample inside a
# window around its deadline, or at the window's end without one. The deadline grid is phase-locked to
# the samples' arrival, so the state a setpoint is computed from is fresh.
TICK_WINDOW_EARLY = 0.3  # window opens this fraction of a period before the deadline
TICK_WINDOW_LATE = 0.5  # and closes this fraction after it
PHASE_LOCK_GAIN = 0.1  # fraction of the arrival-vs-deadline phase error corrected per tick
PHASE_LOCK_MAX_S = 0.0005  # largest per-tick deadline nudge (keeps the period steady)
RESYNC_AFTER_PERIODS = 5
US_PER_S = 1e6
RATE_MATCH_TOL_HZ = 1e-9
VEHICLE_LINK_TIMEOUT_S = 3.0  # no vehicle HEARTBEAT for this long: the vehicle-link token is dropped
STATE_TIMEOUT_S = 0.5  # no position telemetry for this long in flight: stop streaming, switch the vehicle to HOLD
STATS_WINDOW = 360_000  # loop statistics kept (an hour at 100 Hz)
ATTITUDE_LOG_HZ = 50.0  # ATTITUDE_QUATERNION, recorded for the attitude figures
# Streams this onboard link does not use are switched off: less to encode on the vehicle, less to parse here.
UNUSED_STREAMS = (
    mavlink2.MAVLINK_MSG_ID_ATTITUDE,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    mavlink2.MAVLINK_MSG_ID_ALTITUDE,
)
STATE_STREAM = {  # the position source of each swarm-frame mode
    "origin": mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "global": mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
}
SAFETY_MODE = {"hold": Px4Mode.HOLD, "land": Px4Mode.LAND}
SYS_STATE_HZ = 5.0  # EXTENDED_SYS_STATE: landed state, so a rejoining agent never idles a flying vehicle  # no vehicle HEARTBEAT for this long: the vehicle-link token is dropped


class AgentError(RuntimeError):
    """A start-up or flight failure with a message that says what to check."""


@dataclass
class LoopStats:
    periods_ms: deque[float] = field(default_factory=lambda: deque(maxlen=STATS_WINDOW))
    state_age_ms: deque[float] = field(default_factory=lambda: deque(maxlen=STATS_WINDOW))
    late_ticks: int = 0

    def summary(self) -> dict[str, float]:
        per = np.array(list(self.periods_ms)[1:] or [np.nan])
        age = np.array(list(self.state_age_ms) or [np.nan])
        return {
            "loop_hz": float(1000.0 / np.nanmean(per)) if np.isfinite(np.nanmean(per)) else 0.0,
            "loop_period_p50_ms": float(np.nanpercentile(per, 50)),
            "loop_period_p99_ms": float(np.nanpercentile(per, 99)),
            "state_age_p50_ms": float(np.nanpercentile(age, 50)),
            "state_age_p99_ms": float(np.nanpercentile(age, 99)),
            "late_ticks": self.late_ticks,
        }


class Agent:
    def __init__(self, scenario: Scenario, agent_id: int, link: MavlinkLink, bus: AgentBus, run_dir: Path | None,
                 clock: Callable[[], float] = time.monotonic, wall: Callable[[], float] = time.time) -> None:
        self.sc, self.id, self.link, self.bus = scenario, agent_id, link, bus
        self.spec = scenario.agent(agent_id)
        self.index = agent_id - 1
        self.clock, self.wall = clock, wall
        c = scenario.control
        self.dt = 1.0 / c.rate_hz
        self.params = FormationParams(self.spec.vehicle.model, c.observer, c.position_gains, c.limits, c.yaw_rad, self.dt)
        self.offset = np.array(self.spec.offset_m)
        home = scenario.home
        self.view = VehicleView(origin_enu_m=np.array(self.spec.spawn_m), component_id=link.target_component,
                                frame=c.frame, reference=(home.lat_deg, home.lon_deg, home.alt_m))
        self.hover_estimate: float | None = None
        self.seq = OffboardSequencer(prestream_s=c.offboard_prestream_s, land_timeout_s=c.land_timeout_s)
        self.rec = Recorder(run_dir, agent_id)
        self.stats = LoopStats()
        self.p_hat = np.zeros(3)
        self.v_hat = np.zeros(3)
        self.tx_seq = 0
        self.t0_wall: float | None = None
        self.engaged_wall: float | None = None
        self.stale_reported: set[int] = set()
        self.stale_events = 0
        self._last_hb = -np.inf
        self._boot = clock()
        self.lost_reported: set[int] = set()
        self.topology_drops = 0
        self.topo = TopologyDoc(0, scenario.topology.w, scenario.topology.b)  # until the launcher's arrives
        self.neighbours: dict[int, float] = {}
        self.b_i = 0.0
        self.apply_topology(self.topo)

    def apply_topology(self, doc: TopologyDoc) -> None:
        """Switch graph at a tick boundary: re-declare subscriptions, take new gains, acknowledge."""
        self.topo = doc
        self.neighbours = doc.in_neighbours(self.id)  # {neighbour id: w_ij}
        self.stale_reported &= set(self.neighbours)  # former neighbours are no longer reported
        self.lost_reported &= set(self.neighbours)
        self.b_i = float(doc.b[self.index])
        self.params = replace(self.params, observer=doc.observer_gains.get(self.id, self.sc.control.observer))
        self.bus.set_neighbours(set(self.neighbours), self.b_i > 0)
        if doc.version > 0:
            self.bus.publish_ack(doc.version)
            log.info("applied topology v%d: hears %s%s", doc.version, sorted(self.neighbours) or "nobody",
                     " and the leader" if self.b_i > 0 else "")

    def _maybe_new_topology(self, payload: bytes | None) -> None:
        if payload is None:
            return
        try:
            doc = TopologyDoc.from_json(payload, self.sc.n)
        except (TopologyError, TypeError, ValueError) as exc:
            self.topology_drops += 1
            log.warning("dropped topology document: %s", exc)
            return
        if doc.version > self.topo.version:
            self.apply_topology(doc)

    # -- MAVLink edge -------------------------------------------------------------------------
    def _time_boot_ms(self) -> int:
        return int((self.clock() - self._boot) * 1000) & 0xFFFFFFFF

    def _send_heartbeat(self, now: float) -> None:
        if now - self._last_hb >= HEARTBEAT_PERIOD_S:
            self._last_hb = now
            self.link.send(self.link.mav.heartbeat_encode(
                type=mavlink2.MAV_TYPE_GCS, autopilot=mavlink2.MAV_AUTOPILOT_INVALID,
                base_mode=0, custom_mode=0, system_status=mavlink2.MAV_STATE_ACTIVE))

    def _send_command(self, cmd: Command) -> None:
        p = cmd.params
        self.link.send(self.link.mav.command_long_encode(
            target_system=self.link.target_system, target_component=self.link.target_component,
            command=cmd.command, confirmation=0,
            param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4], param6=p[5], param7=p[6]))

    def _set_interval(self, msg_id: int, rate_hz: float | None) -> None:
        """Ask for a stream at rate_hz, or switch it off with None."""
        interval_us = MESSAGE_INTERVAL_DISABLE_US if rate_hz is None else US_PER_S / rate_hz
        self._send_command(Command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                                   (float(msg_id), interval_us, 0.0, 0.0, 0.0, 0.0, 0.0)))

    def _request_streams(self) -> None:
        for frame, msg_id in STATE_STREAM.items():
            self._set_interval(msg_id, self.sc.control.telemetry_hz if frame == self.sc.control.frame else None)
        self._set_interval(mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, ATTITUDE_LOG_HZ)
        self._set_interval(mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, SYS_STATE_HZ)
        for msg_id in UNUSED_STREAMS:
            self._set_interval(msg_id, None)

    def _send_setpoint(self, eta_d: np.ndarray, thrust: float) -> None:
        q = quat_enu_flu_to_ned_frd(euler_to_quat(eta_d))  # the one ENU/FLU -> NED/FRD conversion
        self.link.send(self.link.mav.set_attitude_target_encode(
            time_boot_ms=self._time_boot_ms(), target_system=self.link.target_system,
            target_component=self.link.target_component, type_mask=ATTITUDE_THRUST_TYPE_MASK,
            q=[float(x) for x in q], body_roll_rate=0.0, body_pitch_rate=0.0, body_yaw_rate=0.0,
            thrust=float(thrust)))

    def _drain(self, now: float) -> None:
        for msg in self.link.poll():
            self.view.handle(msg, now)

    def _wait_io(self, until: float, new_state_after: int | None = None) -> None:
        """Process incoming MAVLink until the deadline (the only place the loop sleeps), or, with
        `new_state_after`, until a position sample newer than that count has arrived."""
        while new_state_after is None or self.view.state_count == new_state_after:
            timeout = until - self.clock()
            if timeout <= 0:
                return
            ready, _, _ = select.select([self.link], [], [], timeout)
            if ready:
                self._drain(self.clock())

    # -- start-up -----------------------------------------------------------------------------
    def connect(self, stop: StopFlag) -> None:
        """Block (bounded) until the vehicle's HEARTBEAT and first position arrive."""
        c = self.sc.control
        deadline = self.clock() + c.heartbeat_timeout_s
        where = self.link.transport.description
        requested = False
        while not stop.is_set():
            now = self.clock()
            self._send_heartbeat(now)
            if self.view.heartbeat_at is not None and not requested:
                self._request_streams()
                requested = True
            if self.view.heartbeat_at is not None and self.view.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
                raise AgentError(
                    f"agent {self.id}: system {self.link.target_system} on {where} is not a PX4 autopilot "
                    f"(HEARTBEAT autopilot {self.view.autopilot}, expected {mavlink2.MAV_AUTOPILOT_PX4}); its "
                    "offboard semantics differ (e.g. ArduPilot reads thrust as climb rate)")
            if self.view.heartbeat_at is not None and self.view.p is not None:
                log.info("vehicle %d connected on %s (sysid %d)", self.id, where, self.link.target_system)
                return
            if now > deadline:
                if self.view.heartbeat_at is None:
                    what = "no HEARTBEAT"
                    hint = ("is the vehicle running, sending to this endpoint, with MAV_SYS_ID "
                            f"{self.link.target_system}?")
                    if self.link.counters.bad_signature:
                        hint = f"{self.link.counters.bad_signature} frames failed the signature check: do the keys match?"
                    elif self.link.counters.foreign:
                        hint = f"{self.link.counters.foreign} frames came from another system id: check target_system"
                else:
                    what = f"HEARTBEAT but no {mavlink2.mavlink_map[STATE_STREAM[c.frame]].msgname}"
                    hint = "does the vehicle stream its position (SET_MESSAGE_INTERVAL accepted)?"
                raise AgentError(f"agent {self.id}: {what} from system {self.link.target_system} on {where} "
                                 f"within {c.heartbeat_timeout_s:.0f} s; {hint}")
            self._wait_io(min(now + 0.05, deadline))
        raise AgentError(f"agent {self.id}: stopped by {stop.signal_name} before the vehicle connected")

    # -- the control tick ---------------------------------------------------------------------
    def _neighbour_arrays(self, now: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """Fresh, live in-neighbour estimates; the stale and the lost get weight 0 (left out of eq. 8)."""
        fresh = self.bus.neighbour_estimates(now)
        k = max(1, len(self.neighbours))
        nbr_p, nbr_v, nbr_f = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
        w = np.zeros(k)
        n_fresh = 0
        timeout = self.sc.control.neighbour_timeout_s
        for slot, (j, w_ij) in enumerate(sorted(self.neighbours.items())):
            f = fresh.get(j)
            if self.bus.is_lost(j):
                if j not in self.lost_reported:
                    self.lost_reported.add(j)
                    self.stale_events += 1
                    log.warning("neighbour %d lost (liveliness token gone); left out of the observer", j)
                continue
            self.lost_reported.discard(j)
            if f is not None and now - f.seen_at <= timeout:
                est: Estimate = f.value  # type: ignore[assignment]
                nbr_p[slot], nbr_v[slot], nbr_f[slot], w[slot] = est.p_hat, est.v_hat, est.offset, w_ij
                n_fresh += 1
                if j in self.stale_reported:
                    self.stale_reported.discard(j)
                    log.info("neighbour %d is back", j)
            elif self.seq.engaged and j not in self.stale_reported:
                self.stale_reported.add(j)
                self.stale_events += 1
                log.warning("neighbour %d: no estimate for %.1f s; left out of the observer", j, timeout)
        return nbr_p, nbr_v, nbr_f, w, n_fresh

    def _leader(self, now: float) -> tuple[np.ndarray, np.ndarray, float, bool]:
        if self.b_i <= 0:
            return np.zeros(3), np.zeros(3), 0.0, False
        f = self.bus.leader_state(now)
        if f is None or now - f.seen_at > self.sc.control.neighbour_timeout_s:
            return np.zeros(3), np.zeros(3), 0.0, False
        ls: LeaderState = f.value  # type: ignore[assignment]
        return ls.p, ls.v, self.b_i, True

    def tick(self, now: float, period_ms: float) -> None:
        self._drain(now)
        self._send_heartbeat(now)
        if self.t0_wall is None:
            self.t0_wall = self.bus.start_time(now)
        self._maybe_new_topology(self.bus.topology_update(now))
        v = self.view
        self.bus.set_vehicle_alive(v.heartbeat_at is not None and now - v.heartbeat_at < VEHICLE_LINK_TIMEOUT_S)
        if v.p is None or v.v is None:
            return
        for cmd in self.seq.update(now, v):
            self._send_command(cmd)
        if self.engaged_wall is None and self.seq.engaged and self.t0_wall is not None:
            self.engaged_wall = self.wall()
            log.info("OFFBOARD and synchronised start: formation control engaged, observer starts at own position")
        engaged = self.engaged_wall is not None and self.seq.engaged
        nbr_p, nbr_v, nbr_f, w, n_fresh = self._neighbour_arrays(now)
        p0, v0, b, leader_fresh = self._leader(now)
        self.p_hat, self.v_hat, sp = formation_tick(
            v.p, v.v, self.p_hat, self.v_hat, self.offset, nbr_p, nbr_v, nbr_f, w, np.array(b), p0, v0,
            np.array(engaged), self.params)
        state_age_ms = (now - v.state_at) * 1000.0 if v.state_at is not None else np.nan
        if self.seq.engaged and v.state_at is not None and now - v.state_at > STATE_TIMEOUT_S:
            # flying blind on frozen state is worse than nothing: stop, and let the vehicle hold
            self.seq.request_safety(now, Px4Mode.HOLD, f"no position telemetry for {now - v.state_at:.1f} s")
        elif engaged:
            reason = breach(self.spec.safety, v.p, v.v, v.eta)
            if reason is not None:
                self.seq.request_safety(now, SAFETY_MODE[self.spec.safety.action], reason)
        if self.seq.streaming:
            # Until the synchronised start a landed vehicle idles, level, at minimum thrust; one already
            # in the air (an agent that rejoins) is held by the same law with the observer frozen.
            idle = not engaged and v.landed_state == mavlink2.MAV_LANDED_STATE_ON_GROUND
            thrust = self.sc.control.limits.min_thrust_fraction if idle else float(sp.thrust)
            eta_d = np.array([0.0, 0.0, self.sc.control.yaw_rad]) if idle else sp.eta_d
            self._send_setpoint(eta_d, thrust)
            self.stats.state_age_ms.append(state_age_ms)
            if engaged:
                self.hover_estimate = hover_thrust_update(self.hover_estimate, thrust, v.v, v.eta)
        self.tx_seq += 1
        t_wall = self.wall()
        if not self.seq.streaming:
            eta_d, thrust = np.full(3, np.nan), np.nan
        self.bus.publish_estimate(Estimate(self.id, self.tx_seq, t_wall, self.p_hat, self.v_hat, self.offset))
        if self.tx_seq % STATUS_EVERY_TICKS == 0:
            self._publish_status(t_wall)
        self.rec.row(
            [f"{t_wall:.6f}", self.seq.phase.value, v.mode.name if v.mode else "", int(v.armed), int(engaged)]
            + [float(x) for x in np.concatenate([v.p, v.v, self.p_hat, self.v_hat, v.eta, eta_d])]
            + [thrust, state_age_ms, period_ms, n_fresh, int(leader_fresh)])

    def _publish_status(self, t_wall: float) -> None:
        v = self.view
        recent = list(self.stats.periods_ms)[-100:]
        self.bus.publish_status(AgentStatus(
            agent_id=self.id, seq=self.tx_seq, t=t_wall, phase=self.seq.phase.value,
            mode=v.mode.name if v.mode else "?", armed=v.armed,
            p=[float(x) for x in v.p] if v.p is not None else [], v=[float(x) for x in v.v] if v.v is not None else [],
            p_hat=[float(x) for x in self.p_hat], engaged_t=self.engaged_wall,
            loop_hz=float(1000.0 / np.mean(recent)) if recent else 0.0,
            loop_period_p99_ms=float(np.percentile(recent, 99)) if recent else 0.0,
            stale_neighbours=sorted(self.stale_reported | self.lost_reported), dropped=self.dropped,
            topology_version=self.topo.version))

    @property
    def dropped(self) -> int:
        return self.link.counters.dropped + self.bus.dropped + self.topology_drops

    def _phase_nudge(self, deadline: float) -> float:
        """Deadline correction that moves the grid onto the telemetry arrivals."""
        if self.view.state_at is None or abs(self.sc.control.telemetry_hz - self.sc.control.rate_hz) > RATE_MATCH_TOL_HZ:
            return 0.0
        err = (self.view.state_at - deadline + self.dt / 2) % self.dt - self.dt / 2
        return float(np.clip(PHASE_LOCK_GAIN * err, -PHASE_LOCK_MAX_S, PHASE_LOCK_MAX_S))

    def _wait_tick(self, deadline: float) -> None:
        """Return at the first fresh state sample in the window around `deadline`, or at its end."""
        self._wait_io(deadline - TICK_WINDOW_EARLY * self.dt)
        self._wait_io(deadline + TICK_WINDOW_LATE * self.dt, new_state_after=self.view.state_count)

    def run(self, stop: StopFlag, duration_s: float | None = None) -> int:
        self.connect(stop)
        next_t = self.clock()
        last_tick: float | None = None
        end_at = None if duration_s is None else next_t + duration_s
        while True:
            self._wait_tick(next_t)
            now = self.clock()
            period_ms = (now - last_tick) * 1000.0 if last_tick is not None else np.nan
            if last_tick is not None:
                self.stats.periods_ms.append(period_ms)
            last_tick = now
            if (stop.is_set() or (end_at is not None and now >= end_at)) and self.seq.phase not in (Phase.LANDING, Phase.DONE, Phase.FAILED):
                log.info("landing (%s)", stop.signal_name or "end of run")
                self.seq.request_land(now)
            self.tick(now, period_ms)
            if self.seq.phase in (Phase.DONE, Phase.FAILED):
                break
            next_t += self.dt + self._phase_nudge(next_t)
            if now - next_t > RESYNC_AFTER_PERIODS * self.dt:
                self.stats.late_ticks += 1
                next_t = now + self.dt
        self._publish_status(self.wall())
        return 0 if self.seq.phase is Phase.DONE else 1

    def facts(self) -> dict:
        return {
            "id": self.id,
            "engaged_wall": self.engaged_wall,
            "t0_wall": self.t0_wall,
            "final_phase": self.seq.phase.value,
            "failure": self.seq.failure,
            "dropped_messages": self.dropped,
            "stale_neighbour_events": self.stale_events,
            "mavlink": vars(self.link.counters),
            "hover_thrust_configured": self.spec.vehicle.model.hover_thrust,
            "hover_thrust_estimate": self.hover_estimate,
            **self.stats.summary(),
        }


def open_vehicle_link(scenario: Scenario, agent_id: int, run_dir: Path | None) -> MavlinkLink:
    """The agent's MAVLink endpoint: the scenario's connection string, or PX4 SITL's ports."""
    spec = scenario.agent(agent_id)
    m = scenario.mavlink
    ep = vehicle_endpoints(agent_id, m.host, m.vehicle_base_port, m.gcs_base_port)
    endpoint = parse_endpoint(spec.link.connection) if spec.link.connection else Endpoint("udpin", m.host, ep.gcs_port)
    link = MavlinkLink(
        endpoint, GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER,
        target_system=spec.link.target_system or ep.system_id, target_component=spec.link.target_component,
        tlog_path=run_dir / f"agent_{agent_id}.tlog" if run_dir is not None else None,
        signing_key=load_key(m.signing) if m.signing.enabled else None)
    if spec.link.connection is None:
        link.transport.set_default_remote(m.host, ep.vehicle_port)  # type: ignore[attr-defined]
    return link


def run_agent(scenario: Scenario, agent_id: int, run_dir: Path | None, stop: StopFlag,
              duration_s: float | None = None, zenoh_mode: str | None = None,
              zenoh_connect: tuple[str, ...] = ()) -> int:
    session_spec = session_spec_for(scenario.zenoh, role=f"agent{agent_id}", mode=zenoh_mode,
                                    connect=zenoh_connect or scenario.agent(agent_id).zenoh_connect)
    with ExitStack() as stack:
        link = stack.enter_context(open_vehicle_link(scenario, agent_id, run_dir))
        session = stack.enter_context(open_session(session_spec))
        bus = AgentBus(session, scenario.swarm_id, agent_id)
        stack.callback(bus.close)
        agent = Agent(scenario, agent_id, link, bus, run_dir)
        stack.callback(agent.rec.close)
        stack.callback(lambda: agent.rec.facts(agent.facts()))
        agent._maybe_new_topology(bus.fetch_topology())  # a late joiner takes the current version
        return agent.run(stop, duration_s)
