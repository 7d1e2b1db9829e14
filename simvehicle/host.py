"""A process hosting one or many vehicles (`simvehicle --id 3` or `--ids 1-32`), as PX4's multi-instance
SITL runs many autopilots on one machine: every vehicle keeps its own sysid, ports, MAVLink servers, state
machine, failsafes, signing, parameters and telemetry schedule (`SimVehicle`); only the physics is shared.

One loop for 1..N vehicles, on one wake grid: every wake steps the physics that is due (`simvehicle.physics`:
a vehicle alone on floats, vehicles with equal inner-loop parameters as one batch, compiled or in numpy, chosen
once here), then serves every vehicle's links (a host's fixed-rate telemetry encoded together, its agents'
attitude setpoints read and checked together: `telemetry_batch`, `setpoint_intake`).
"""
from __future__ import annotations

import logging
import selectors
import time
from collections import deque
from pathlib import Path
from typing import Sequence

from gcs.mavlink.udp import UdpTransport
from gcs.runtime import Clock, HostedTag, SystemClock, settle_heap
from gcs.scenario.model import Scenario

from .physics import FloatPhysics, PhysicsChoice, choose_physics, physics_for
from .setpoint_intake import AttitudeTargetBatch
from .telemetry_batch import MIN_VEHICLES, TelemetryBatch
from .vehicle import LoopConfig, LoopStats, SimVehicle, Stop, TransportFactory, udp_transport, udp_transports

log = logging.getLogger(__name__)


class VehicleTag(HostedTag, label="vehicle"):
    """In a hosted process, each line a vehicle logs says which vehicle it is."""


class VehicleHost:
    """The vehicles of `ids` in one process; `tick(now)` is one wake for all of them."""

    def __init__(self, scenario: Scenario, ids: Sequence[int], now: float, loop: LoopConfig = LoopConfig(),
                 transports: TransportFactory = udp_transport, wall: float | None = None,
                 physics: PhysicsChoice | None = None, flight_log_dir: Path | None = None) -> None:
        """`physics`: how batches step (`choose_physics`; None: chosen now, as the scenario says).
        `flight_log_dir`: where each vehicle writes its ULog (None: none)."""
        self.loop = loop
        self._selector: selectors.BaseSelector | None = None
        self.stats = LoopStats(lateness_s=deque(maxlen=loop.stats_window), wake_late_s=deque(maxlen=loop.stats_window))
        self.vehicles: list[SimVehicle] = []
        try:
            for i in ids:
                v = SimVehicle(scenario, scenario.agent(i), now, loop, transports, wall=wall,
                               flight_log_dir=flight_log_dir)
                self.vehicles.append(v)
        except BaseException:
            self.close()
            raise
        choice = choose_physics(scenario, ids) if physics is None else physics
        self.physics = physics_for(self.vehicles, choice, now=now, max_lag_s=loop.max_lag_s, stats=self.stats)
        self._selector = _selector_for([server for v in self.vehicles for server in v.servers])
        # the fixed-rate streams of all the vehicles, encoded together at each wake (alone: frame by frame)
        self.telemetry = TelemetryBatch() if len(self.vehicles) >= MIN_VEHICLES else None
        # and their agents' attitude setpoints, read and checked together (alone: message by message)
        self.setpoints = AttitudeTargetBatch() if len(self.vehicles) >= MIN_VEHICLES else None

    def tick(self, now: float) -> None:
        for physics in self.physics:
            physics.step(now)
        # one readiness check for every link of every vehicle, then reads only where datagrams wait
        readable = None if self._selector is None else {key.data for key, _ in self._selector.select(0)}
        if self.telemetry is not None:  # the fixed-rate streams of every vehicle first, encoded together
            for v in self.vehicles:
                v.begin_wake(now)
                v.send_fixed_rate(self.telemetry)
            self.telemetry.send()
        if self.setpoints is not None:  # every vehicle's input, the setpoints checked together, then the rest
            for v in self.vehicles:
                VehicleTag.run(v.agent.id, v.read, now, readable, self.setpoints)
            self.setpoints.apply()
        for v in self.vehicles:
            VehicleTag.run(v.agent.id, v.serve, now, readable, self.setpoints is None)
        self.stats.wakes += 1

    def close(self) -> None:
        if self._selector is not None:
            self._selector.close()
        for v in self.vehicles:
            v.close()


def _selector_for(servers: list) -> selectors.BaseSelector | None:
    """A selector over every server's UDP socket (one per transport for its life), or None: then every server
    polls its transport."""
    if len(servers) <= 2 or not all(isinstance(server.transport, UdpTransport) for server in servers):
        return None  # one vehicle (its reads cost what a readiness check costs), or a transport of another kind
    sel = selectors.DefaultSelector()
    try:
        for server in servers:
            sel.register(server.transport, selectors.EVENT_READ, server)
    except (OSError, ValueError):
        sel.close()
        return None
    return sel


def run(
    scenario: Scenario,
    ids: int | Sequence[int],
    stop: Stop,
    clock: Clock | None = None,
    loop: LoopConfig = LoopConfig(),
    transports: TransportFactory | None = None,
    flight_log_dir: Path | None = None,
) -> LoopStats:
    """Run the vehicles of `ids` until `stop` is set; returns the host's loop statistics. Their UDP links bind
    mavlink.listen_host and send to mavlink.remote_host (both mavlink.host unless given); with `flight_log_dir`
    each writes `vehicle_<id>.ulg` there."""
    clock = clock or SystemClock()
    m = scenario.mavlink
    transports = transports or udp_transports(m.listen_host, m.remote_host)
    ids = (ids,) if isinstance(ids, int) else tuple(ids)
    physics = choose_physics(scenario, ids)  # before the clock starts, so that no step is late
    start = clock.now()
    host = VehicleHost(scenario, ids, start, loop, transports, wall=clock.wall(), physics=physics,
                       flight_log_dir=flight_log_dir)
    for v in host.vehicles:
        ep = v.endpoints
        log.info("vehicle %d up: sysid %d compid %d, listening on %s:%d, sending to %s:%d; physics %g Hz, attitude %g Hz",
                 v.agent.id, ep.system_id, ep.component_id, m.listen_host or ep.host, ep.vehicle_port,
                 m.remote_host or ep.host, ep.gcs_port, v.spec.physics_hz, v.spec.attitude_hz)
    with VehicleTag.installed(len(ids) > 1):
        if len(ids) > 1:
            alone = sum(isinstance(p, FloatPhysics) for p in host.physics)
            log.info("hosting %d vehicles, physics in %d batch(es) and %d alone", len(ids), len(host.physics) - alone,
                     alone)
        settle_heap()
        cpu0 = time.process_time()
        wake = start
        try:
            while not stop.is_set():
                now = clock.now()
                host.stats.wake_late_s.append(now - wake)
                host.tick(now)
                wake += loop.wake_period_s
                if wake < now:  # overran a wake: keep the grid, skip the missed wakes
                    wake += loop.wake_period_s * (1 + int((now - wake) / loop.wake_period_s))
                clock.sleep_until(wake)
        finally:
            host.stats.wall_s = clock.now() - start
            host.stats.cpu_s = time.process_time() - cpu0
            host.close()
    physics_hz = host.vehicles[0].spec.physics_hz * len(host.physics)
    log.info("%s", host.stats.summary(physics_hz))
    return host.stats
