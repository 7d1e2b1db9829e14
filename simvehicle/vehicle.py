"""One PX4-like vehicle (`SimVehicle`): its state machine, MAVLink servers, parameters, failsafes, the command its
inner loop tracks and its telemetry, driven by the injected time of each wake (`serve(now)`); its body is stepped by
its host's physics (`simvehicle.physics`) and handed back every wake (`adopt`). Also the loop's configuration and
figures (`LoopConfig`, `LoopStats`) and PX4's UDP links (`udp_transports`).
"""
from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Protocol

import numpy as np

from gcs.control.frames import enu_offset_to_geodetic
from gcs.control.inner_loop import InnerLoopState, initial_state
from gcs.control.quadrotor import RigidBodyState
from gcs.mavlink.endpoint import EndpointError, Transport
from gcs.mavlink.px4 import Px4Mode, VehicleEndpoints
from gcs.mavlink.signing import ReplayGuard, load_key, signing_timestamp
from gcs.mavlink.udp import PeerPolicy, UdpTransport
from gcs.scenario.model import AgentSpec, Scenario

from .autopilot import AutopilotParams, InnerCommand, idle, mode_command
from .flight_log import VehicleFlightLog, vehicle_logs
from .mission import MissionStore
from .mission_flight import Geo, MissionRunner
from .params import BootValues, ParamStore
from .physics import inner_loop_params
from .server import MavlinkServer, VehicleContext
from .snapshot import BodyView, VehicleSnapshot, WakeNoise
from .offboard import OffboardTracker
from .setpoints import AttitudeSetpoint, RateSetpoint, TrajectoryCommand
from .state import Behaviour, FlightState
from .telemetry import Identity, Snapshot

if TYPE_CHECKING:
    from .setpoint_intake import AttitudeTargetBatch
    from .telemetry_batch import TelemetryBatch

log = logging.getLogger(__name__)


TransportFactory = Callable[[VehicleEndpoints], Transport]


def udp_transports(listen_host: str | None = None, remote_host: str | None = None) -> TransportFactory:
    """PX4's links (`mavlink start -u PORT -o REMOTE_PORT -t PARTNER`): bound to the vehicle port on `listen_host`,
    sending to the fixed remote port on `remote_host` and to whoever last spoke (both default to the endpoint's
    host: 127.0.0.1 in a SITL swarm; listen on 0.0.0.0 for agents on another machine)."""
    def make(ep: VehicleEndpoints) -> Transport:
        bind, remote = listen_host or ep.host, remote_host or ep.host
        return UdpTransport((bind, ep.vehicle_port), (remote, ep.gcs_port), PeerPolicy.ALSO,
                            f"udp:{bind}:{ep.vehicle_port}->{remote}:{ep.gcs_port}")
    return make


udp_transport = udp_transports()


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
    """One PX4-like vehicle. Owns its sockets; `serve(now)` does one wake's worth of everything but the physics."""

    def __init__(self, scenario: Scenario, agent: AgentSpec, now: float, loop: LoopConfig = LoopConfig(),
                 transports: TransportFactory = udp_transport, wall: float | None = None,
                 flight_log_dir: Path | None = None) -> None:
        """`flight_log_dir`: where its ULog goes (`vehicle_<id>.ulg`); None: no flight log."""
        spec = agent.vehicle
        self.agent, self.spec, self.loop = agent, spec, loop
        self.model = spec.model
        self.params = inner_loop_params(spec)
        self.autopilot = AutopilotParams(spec.model, spec.hold_gains, scenario.control.limits)
        self.spawn = np.asarray(agent.spawn_m, dtype=float)
        self.wind = tuple(float(w) for w in spec.wind_n) if any(spec.wind_n) else None
        self.rng = np.random.default_rng(spec.noise.seed + agent.id)
        self.noise = WakeNoise(spec.noise, self.rng)
        # The host's physics steps the body (`simvehicle.physics`); `body` and `on_ground` are what the autopilot
        # and telemetry read of it, handed back once per wake (`adopt`).
        start = self.initial_state()
        self.body: RigidBodyState = start.body
        self.on_ground = bool(start.on_ground)
        self.boot_s = now
        self.wall0 = time.time() if wall is None else wall
        self.endpoints = scenario.endpoints(agent.id)
        h = scenario.home
        identity = Identity(self.endpoints, *enu_offset_to_geodetic(self.spawn, h.lat_deg, h.lon_deg, h.alt_m),
                            position_estimate=spec.position_estimate)
        self.home = h
        filt = spec.command_filter
        self.px4_params = ParamStore(BootValues(
            system_id=self.endpoints.system_id, hover_thrust=spec.model.hover_thrust,
            max_tilt_deg=float(np.degrees(scenario.control.limits.max_tilt_rad)),
            max_rate_deg_s=tuple(float(np.degrees(r)) for r in filt.max_rate_rad_s), behaviour=Behaviour.from_spec(spec)))
        self.missions = MissionStore()
        geo = Geo(lat0_deg=h.lat_deg, lon0_deg=h.lon_deg, alt0_m=h.alt_m, home_alt_m=identity.home_alt_m)
        self.fsm = FlightState(self.px4_params.behaviour, boot_s=now, mission=MissionRunner(self.missions, geo),
                               home_m=self.spawn.copy())
        self.fsm.update(now, True, self.spawn, 0.0)
        self.command: InnerCommand = idle(0.0)
        self._command_at = -np.inf
        self._command_setpoint: AttitudeSetpoint | None = None  # in OFFBOARD, armed: the setpoint of the command
        self._offboard = False  # the last command was OFFBOARD's
        self.offboard = OffboardTracker()  # the outer loop of trajectory and body-rate setpoints
        self.replay = ReplayGuard(timestamp=signing_timestamp(self.wall0))
        self.context = VehicleContext(identity, self.fsm, self.px4_params, self.missions, self.snapshot, self.replay,
                                      flight_logs=lambda: vehicle_logs(flight_log_dir, agent.id),
                                      attitude=lambda: self.body.eta, geo=geo, local_origin_m=self.spawn.copy())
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
        self._now = now
        self._wake_at: float | None = None
        self._snapshot_cache: Snapshot | None = None
        self._load_mark = (now, time.process_time())
        self.load_permille = 0
        self.flight_log = None if flight_log_dir is None else VehicleFlightLog(
            flight_log_dir, vehicle_id=agent.id, identity=identity, parameters=self.px4_params.typed(), boot_s=now,
            boot_wall_s=self.wall0)

    def _use_signing_key(self, key: bytes | None) -> None:
        for server in self.servers:
            server.use_signing_key(key)

    @property
    def contact(self) -> bool:
        return self.on_ground

    def initial_state(self) -> InnerLoopState:
        """The inner loop's state at power-on: at rest on its spawn point, level, heading east (yaw 0)."""
        return initial_state(self.spawn.copy())

    def adopt(self, body: RigidBodyState, on_ground: bool) -> None:
        """The body after this wake's physics steps (`simvehicle.physics`)."""
        self.body, self.on_ground = body, on_ground

    def begin_wake(self, now: float) -> None:
        """A new wake at `now`: the time its telemetry carries, and its sensor noise (one draw, shared by every
        message of the wake)."""
        self._now = self._wake_at = now
        self._snapshot_cache = None
        self.noise.new_wake()

    def send_fixed_rate(self, batch: "TelemetryBatch") -> None:
        """This wake's fixed-rate streams that `batch` takes, first of everything the wake sends (as PX4 publishes
        its estimate as soon as it has it); `serve` sends the rest. After `begin_wake`."""
        for server in self.servers:
            server.send_fixed_rate(self._now, 0.5 * self.loop.wake_period_s, batch)

    def read(self, now: float, readable: "set[object] | None" = None,
             batch: "AttitudeTargetBatch | None" = None) -> None:
        """MAVLink in, from the servers in `readable` (or all): every message dispatched in the order it arrived, or,
        if this wake brought nothing but plain SET_ATTITUDE_TARGET frames, left to `batch` with the host's others."""
        if self._wake_at != now:
            self.begin_wake(now)
        self._snapshot_cache = None  # one snapshot per wake for every link, taken after the commands below
        servers = [server for server in self.servers if readable is None or server in readable]
        if batch is None:
            for server in servers:
                server.poll(now)
            return
        reads = [(server, server.transport.recv()) for server in servers]
        if not batch.takes(now, reads):
            for server, datagrams in reads:
                server.process(now, datagrams)

    def serve(self, now: float, readable: "set[object] | None" = None, read: bool = True) -> None:
        """Everything but the physics: MAVLink in (`read`; False: read already, this wake), the state machine,
        the command the inner loop tracks, telemetry out on its deadlines."""
        if read:
            self.read(now, readable)
        for server in self.servers:  # what was rejected, said here in this vehicle's name (read alone or hosted)
            server.log_rejects(now)
        body = self.body
        self.fsm.update(now, self.contact, body.p, float(body.eta[2]), body.v)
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
        self._log_flight(now, texts)

    def _log_flight(self, now: float, texts: tuple[tuple[int, str], ...]) -> None:
        flight_log = self.flight_log
        if flight_log is not None and flight_log.due(now, self.context, texts, self.fsm):
            flight_log.record(now, body=self.body, spawn=self.spawn, command=self.command, model=self.model,
                              fsm=self.fsm, context=self.context, texts=texts)
        self.context.journal.clear()

    def _update_command(self, now: float) -> None:
        fsm = self.fsm
        if fsm.mode == Px4Mode.OFFBOARD:
            sp = fsm.setpoint
            if fsm.armed and isinstance(sp, (TrajectoryCommand, RateSetpoint)):
                self._offboard, self._command_setpoint = True, None
                if now - self._command_at >= 1.0 / self.loop.autopilot_hz:  # an outer loop, at the autopilot's rate
                    self.command = self.offboard.command(sp, self.body, now, self.autopilot, fsm.behaviour)
                    self._command_at = now
                return
            self.offboard.stop()
            if fsm.armed and sp is not None and sp is self._command_setpoint:
                return  # armed, the command is this setpoint's: rebuilt only for a new one
            self._command_setpoint = sp if fsm.armed else None  # disarmed: idle at the current heading, every wake
            self._offboard = True
        else:
            left_offboard, self._offboard, self._command_setpoint = self._offboard, False, None
            self.offboard.stop()
            if (not left_offboard and fsm.armed and not fsm.ground_idle
                    and now - self._command_at < 1.0 / self.loop.autopilot_hz):
                return  # the autopilot's position controller runs at its own rate (from the wake OFFBOARD ends)
        self.command = mode_command(fsm, self.body, self.autopilot)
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
        return VehicleSnapshot(self.body_view())

    def body_view(self) -> BodyView:
        """This wake's body, command and modes, as telemetry reads them (`VehicleSnapshot`)."""
        return BodyView(body=self.body, contact=self.contact, command=self.command, model=self.model, fsm=self.fsm,
                        noise=self.noise, home=self.home, spawn=self.spawn, wall0=self.wall0,
                        elapsed_s=self._now - self.boot_s, load_permille=self.load_permille,
                        link_errors=self._link_errors, uplink_loss=self._uplink_loss)

    def _link_errors(self) -> int:
        return sum(server.rejected_total for server in self.servers)

    def _uplink_loss(self) -> float:
        return self.server.uplink.loss

    def close(self) -> None:
        for server in self.servers:
            server.close()
        if self.flight_log is not None:
            self.flight_log.close()

