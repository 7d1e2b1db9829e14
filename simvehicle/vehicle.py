"""The vehicle loop: physics + attitude TSMC (`gcs.control.inner_loop.inner_step_c`, on plain floats) on fixed
deadlines, the PX4 state machine, and the MAVLink server, all driven by one injected clock.

Pacing: step deadlines advance by exactly dt (`next_t += dt`, never a variable dt). The loop wakes
every `wake_period_s` and runs the steps that are due in a batch, then serves the socket and the
telemetry. If it falls more than `max_lag_s` behind it logs and resynchronises instead of spiralling.
"""
from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Callable, Protocol

import numpy as np

from gcs.control.frames import (
    enu_offset_to_geodetic,
    enu_to_ned,
    euler_enu_to_ned,
    euler_to_quat,
    flu_to_frd,
    quat_enu_flu_to_ned_frd,
)
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, InnerLoopState, initial_state, inner_step_c
from gcs.control.numerics import split3
from gcs.mavlink.endpoint import EndpointError, Transport
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, Px4Mode, VehicleEndpoints
from gcs.mavlink.signing import ReplayGuard, load_key, signing_timestamp
from gcs.mavlink.udp import PeerPolicy, UdpTransport
from gcs.runtime import Clock, SystemClock
from gcs.scenario.model import AgentSpec, Scenario

from .autopilot import AutopilotParams, InnerCommand, idle, mode_command
from .mission import MissionStore
from .mission_flight import Geo, MissionRunner
from .params import BootValues, ParamStore
from .server import MavlinkServer, VehicleContext
from .state import Behaviour, FlightState
from .telemetry import Identity, Snapshot

log = logging.getLogger(__name__)


def udp_transport(ep: VehicleEndpoints) -> Transport:
    """PX4's link: bound to the vehicle port, sending to the fixed remote port and to whoever last spoke."""
    return UdpTransport((ep.host, ep.vehicle_port), (ep.host, ep.gcs_port), PeerPolicy.ALSO,
                        f"udp:{ep.host}:{ep.vehicle_port}->{ep.gcs_port}")


TransportFactory = Callable[[VehicleEndpoints], Transport]


class Stop(Protocol):
    def is_set(self) -> bool: ...


@dataclass(frozen=True)
class LoopConfig:
    wake_period_s: float = 0.005  # wake at 200 Hz and run the physics steps that are due (a wake costs CPU)
    max_lag_s: float = 0.5  # further behind than this: resynchronise
    autopilot_hz: float = 100.0  # HOLD / LAND / TAKEOFF position controller rate
    stats_window: int = 200_000  # step-lateness samples kept for the exit report

    def __post_init__(self) -> None:
        if not (self.wake_period_s > 0 and self.max_lag_s > 0 and self.autopilot_hz > 0):
            raise ValueError("loop periods and rates must be > 0")


@dataclass
class LoopStats:
    """What the bench reads: steps run, lateness of each step behind its deadline, CPU time."""

    steps: int = 0
    wakes: int = 0
    resyncs: int = 0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    lateness_s: deque = field(default_factory=deque)  # per step: time computed - its deadline
    wake_late_s: deque = field(default_factory=deque)  # per wake: time woken - time asked for

    def summary(self, physics_hz: float) -> str:
        lat = np.asarray(self.lateness_s) * 1e3 if self.lateness_s else np.zeros(1)
        wl = np.asarray(self.wake_late_s) * 1e3 if self.wake_late_s else np.zeros(1)
        rate = self.steps / self.wall_s if self.wall_s > 0 else 0.0
        cpu = 100.0 * self.cpu_s / self.wall_s if self.wall_s > 0 else 0.0
        return (f"stats: wall {self.wall_s:.2f} s, physics {rate:.1f} Hz (nominal {physics_hz:g}), "
                f"steps {self.steps}, wakes {self.wakes}, resyncs {self.resyncs}, "
                f"step lateness p50 {np.percentile(lat, 50):.3f} ms p99 {np.percentile(lat, 99):.3f} ms "
                f"max {lat.max():.3f} ms, wake late p50 {np.percentile(wl, 50):.3f} ms p99 {np.percentile(wl, 99):.3f} ms, "
                f"cpu {cpu:.2f} %")


class SimVehicle:
    """One PX4-like vehicle. Owns its socket; `tick(now)` does one wake's worth of work."""

    def __init__(self, scenario: Scenario, agent: AgentSpec, now: float, loop: LoopConfig = LoopConfig(),
                 transports: TransportFactory = udp_transport, wall: float | None = None) -> None:
        spec = agent.vehicle
        self.agent, self.spec, self.loop = agent, spec, loop
        self.model = spec.model
        self.params = InnerLoopParams.from_rates(spec.model, spec.attitude_gains, spec.command_filter,
                                                 spec.physics_hz, spec.attitude_hz)
        self.autopilot = AutopilotParams(spec.model, spec.hold_gains, scenario.control.limits)
        self.spawn = np.asarray(agent.spawn_m, dtype=float)
        self.wind = tuple(float(w) for w in spec.wind_n) if any(spec.wind_n) else None
        self.rng = np.random.default_rng(spec.noise.seed + agent.id)
        # The physics runs on floats (the fast path of the one inner-loop law); `inner` is its array form
        # for the autopilot and telemetry, refreshed once per wake.
        self._inner_c = InnerLoopComponents.from_state(initial_state(self.spawn.copy()))
        self.inner: InnerLoopState = self._inner_c.to_state()
        self.boot_s = now
        self.wall0 = time.time() if wall is None else wall
        self.endpoints = scenario.endpoints(agent.id)
        h = scenario.home
        identity = Identity(self.endpoints, *enu_offset_to_geodetic(self.spawn, h.lat_deg, h.lon_deg, h.alt_m))
        self.home = h
        filt = spec.command_filter
        self.px4_params = ParamStore(BootValues(
            system_id=self.endpoints.system_id, hover_thrust=spec.model.hover_thrust,
            max_tilt_deg=float(np.degrees(scenario.control.limits.max_tilt_rad)),
            max_rate_deg_s=tuple(float(np.degrees(r)) for r in filt.max_rate_rad_s), behaviour=Behaviour.from_spec(spec)))
        self.missions = MissionStore()
        self.fsm = FlightState(self.px4_params.behaviour, boot_s=now,
                               mission=MissionRunner(self.missions, Geo(h.lat_deg, h.lon_deg, h.alt_m, identity.home_alt_m)))
        self.fsm.update(now, True, self.spawn, 0.0)
        self.command: InnerCommand = idle(0.0)
        self._command_at = -np.inf
        self.replay = ReplayGuard(timestamp=signing_timestamp(self.wall0))
        self.context = VehicleContext(identity, self.fsm, self.px4_params, self.missions, self.snapshot, self.replay)
        self.server = MavlinkServer(self.endpoints, self.context, now, transports(self.endpoints),
                                    on_signing_key=self._use_signing_key)
        self.servers = [self.server]
        m = scenario.mavlink
        if m.gcs_link:  # PX4's second MAVLink instance: listens on 18570 + i, sends to 14550
            self.gcs_endpoints = replace(self.endpoints, vehicle_port=scenario.gcs_link_port(agent.id),
                                         gcs_port=m.gcs_link_remote_port)
            try:
                gcs_transport = transports(self.gcs_endpoints)
            except EndpointError as exc:  # auxiliary, as PX4's extra instances: fly on without it
                log.warning("no GCS link: %s", exc)
            else:
                self.servers.append(MavlinkServer(self.gcs_endpoints, self.context, now, gcs_transport,
                                                  link_mode="normal", link_id=1, on_signing_key=self._use_signing_key))
        if m.signing.enabled:  # a key provisioned before boot, like PX4's on the SD card
            self._use_signing_key(load_key(m.signing))
        self.stats = LoopStats(lateness_s=deque(maxlen=loop.stats_window),
                               wake_late_s=deque(maxlen=loop.stats_window))
        self.next_step = now
        self._now = now
        self._snapshot_cache: Snapshot | None = None
        self._load_mark = (now, time.process_time())
        self.load_permille = 0

    def _use_signing_key(self, key: bytes | None) -> None:
        for server in self.servers:
            server.use_signing_key(key)

    @property
    def contact(self) -> bool:
        return bool(self._inner_c.on_ground)

    def tick(self, now: float) -> None:
        """Run the physics steps due by `now`, serve MAVLink, update the state machine and telemetry."""
        self._now = now
        lag = now - self.next_step
        if lag > self.loop.max_lag_s:
            log.warning("fell %.3f s behind the physics deadline; resynchronising", lag)
            self.stats.resyncs += 1
            self.next_step = now
        dt = self.params.physics_dt
        thrust = float(self.command.thrust_n)
        eta_sp = split3(self.command.eta_sp_rad)
        state = self._inner_c
        while self.next_step <= now:
            state = inner_step_c(state, eta_sp, thrust, self.params, self.wind)
            self.stats.lateness_s.append(now - self.next_step)
            self.next_step += dt
            self.stats.steps += 1
        if state is not self._inner_c:
            self._inner_c, self.inner = state, state.to_state()
        self.stats.wakes += 1
        self._snapshot_cache = None  # one telemetry snapshot per wake, shared by every link
        for server in self.servers:
            server.poll(now)
        body = self.inner.body
        self.fsm.update(now, self.contact, body.p, float(body.eta[2]))
        self._update_command(now)
        self._update_load(now)
        texts = tuple(self.fsm.outbox)
        self.fsm.outbox.clear()
        reached = tuple(self.fsm.mission.reached) if self.fsm.mission is not None else ()
        if reached:
            self.fsm.mission.reached.clear()
        for severity, text in texts:
            log.info("STATUSTEXT: %s", text)
        for seq in reached:
            log.info("mission item %d reached", seq)
        for server in self.servers:
            server.send_due(now, early_s=0.5 * self.loop.wake_period_s, texts=texts, reached=reached)

    def _update_command(self, now: float) -> None:
        autopilot = self.fsm.armed and self.fsm.mode != Px4Mode.OFFBOARD and not self.fsm.ground_idle
        if autopilot and now - self._command_at < 1.0 / self.loop.autopilot_hz:
            return
        self.command = mode_command(self.fsm, self.inner.body, self.autopilot)
        self._command_at = now

    def _update_load(self, now: float) -> None:
        t0, c0 = self._load_mark
        if now - t0 >= 1.0:
            c1 = time.process_time()
            self.load_permille = int(min(1000, 1000 * (c1 - c0) / (now - t0)))
            self._load_mark = (now, c1)

    def snapshot(self) -> Snapshot:
        """Telemetry in wire frames, computed at most once per wake."""
        if self._snapshot_cache is None:
            self._snapshot_cache = self._make_snapshot()
        return self._snapshot_cache

    def _make_snapshot(self) -> Snapshot:
        """Telemetry in wire frames: local NED about the spawn point, FRD body, optional sensor noise."""
        body, noise = self.inner.body, self.spec.noise
        p, v, eta = body.p, body.v, body.eta
        if noise.position_m > 0:
            p = p + self.rng.normal(0.0, noise.position_m, 3)
        if noise.velocity_mps > 0:
            v = v + self.rng.normal(0.0, noise.velocity_mps, 3)
        if noise.attitude_rad > 0:
            eta = eta + self.rng.normal(0.0, noise.attitude_rad, 3)
        lat, lon, alt = enu_offset_to_geodetic(p, self.home.lat_deg, self.home.lon_deg, self.home.alt_m)
        elapsed = self._now - self.boot_s
        fsm, cmd = self.fsm, self.command
        tracking = fsm.armed and fsm.mode != Px4Mode.OFFBOARD and not fsm.ground_idle
        target_p = enu_to_ned(fsm.mode_target_m - self.spawn) if tracking else np.full(3, np.nan)
        target_v = enu_to_ned(fsm.mode_velocity_mps) if tracking else np.full(3, np.nan)
        f_up = self.model.gravity_mps2 if self.contact else cmd.thrust_n / self.model.mass_kg
        mission = fsm.mission.status(fsm.mode == Px4Mode.MISSION) if fsm.mission is not None else None
        return Snapshot(
            time_boot_ms=int(elapsed * 1e3) & 0xFFFFFFFF,
            time_usec=int(elapsed * 1e6),
            p_ned_m=enu_to_ned(p - self.spawn),
            height_m=float(p[2] - self.spawn[2]),
            v_ned_mps=enu_to_ned(v),
            q_ned_frd=quat_enu_flu_to_ned_frd(euler_to_quat(eta)),
            euler_ned_rad=euler_enu_to_ned(eta),
            rates_frd_rad_s=flu_to_frd(body.omega),
            target_q_ned_frd=quat_enu_flu_to_ned_frd(euler_to_quat(cmd.eta_sp_rad)),
            target_thrust=cmd.thrust_normalised(self.model),
            target_type_mask=fsm.setpoint.type_mask if fsm.setpoint is not None else ATTITUDE_THRUST_TYPE_MASK,
            lat_deg=lat,
            lon_deg=lon,
            alt_amsl_m=alt,
            base_mode=fsm.base_mode,
            custom_mode=fsm.custom_mode,
            system_status=fsm.system_status,
            landed_state=fsm.landed_state,
            errors_comm=sum(server.rejected_total for server in self.servers),
            drop_rate_comm=round(10_000 * self.server.uplink.loss),
            load_permille=self.load_permille,
            time_unix_usec=int((self.wall0 + elapsed) * 1e6),
            target_p_ned_m=target_p,
            target_v_ned_mps=target_v,
            target_euler_ned_rad=euler_enu_to_ned(cmd.eta_sp_rad),
            specific_force_frd_mps2=np.array([0.0, 0.0, -f_up]),  # along body z only: the sim has no drag model here
            **({"mission": mission} if mission is not None else {}),
        )

    def close(self) -> None:
        for server in self.servers:
            server.close()


def run(
    scenario: Scenario,
    agent_id: int,
    stop: Stop,
    clock: Clock | None = None,
    loop: LoopConfig = LoopConfig(),
    transports: TransportFactory = udp_transport,
) -> LoopStats:
    """Run agent `agent_id`'s vehicle until `stop` is set; returns the loop statistics."""
    clock = clock or SystemClock()
    agent = scenario.agent(agent_id)
    start = clock.now()
    vehicle = SimVehicle(scenario, agent, start, loop, transports, wall=clock.wall())
    ep = vehicle.endpoints
    log.info("vehicle %d up: sysid %d compid %d, listening on %s:%d, sending to %s:%d; physics %g Hz, attitude %g Hz",
             agent_id, ep.system_id, ep.component_id, ep.host, ep.vehicle_port, ep.host, ep.gcs_port,
             agent.vehicle.physics_hz, agent.vehicle.attitude_hz)
    cpu0 = time.process_time()
    wake = start
    try:
        while not stop.is_set():
            now = clock.now()
            vehicle.stats.wake_late_s.append(now - wake)
            vehicle.tick(now)
            wake += loop.wake_period_s
            if wake < now:  # overran a wake: keep the grid, skip the missed wakes
                wake += loop.wake_period_s * (1 + int((now - wake) / loop.wake_period_s))
            clock.sleep_until(wake)
    finally:
        vehicle.stats.wall_s = clock.now() - start
        vehicle.stats.cpu_s = time.process_time() - cpu0
        vehicle.close()
    log.info("%s", vehicle.stats.summary(agent.vehicle.physics_hz))
    return vehicle.stats
