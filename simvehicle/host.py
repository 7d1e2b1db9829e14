"""A process hosting one or many vehicles (`simvehicle --id 3` or `--ids 1-32`), as PX4's multi-instance
SITL runs many autopilots on one machine: every vehicle keeps its own sysid, ports, MAVLink servers, state
machine, failsafes, signing, parameters and telemetry schedule (`SimVehicle`); only the physics is shared.

Vehicles with the same inner-loop parameters form a `PhysicsBatch`, stepped by the one inner-loop law
(`inner_step_c`) compiled for floats and looped over the vehicles (`compiled`),
or on arrays where numba is missing or switched off (`inner_step_c` works over components: floats for one
vehicle, arrays for a batch; a step costs about as much for 2 vehicles as for 32). A vehicle alone keeps the
float path.
One wake grid for the whole host: every wake runs the physics steps that are due, then serves every vehicle's
links.
"""
from __future__ import annotations

import importlib.util
import logging
import re
import selectors
import time
from collections import deque
from pathlib import Path
from types import ModuleType
from typing import Sequence

import numpy as np

from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, InnerLoopState, inner_step_c
from gcs.control.numerics import split3
from gcs.control.quadrotor import RigidBodyState
from gcs.mavlink.udp import UdpTransport
from gcs.runtime import Clock, HostedTag, SystemClock, settle_heap
from gcs.scenario.model import Scenario

from .vehicle import (LoopConfig, LoopStats, SimVehicle, Stop, TransportFactory, inner_loop_params, paced_deadline,
                      udp_transport, udp_transports)

log = logging.getLogger(__name__)
FROM_SCENARIO = "scenario"  # VehicleHost(laws=...): compiled or not as the scenario says (`compiled_laws`)


def _import_compiled():  # noqa: ANN202
    """`simvehicle.compiled`, imported only where a batch is compiled (numba costs a process start-up time and,
    with the kernel, memory), or None where numba is not installed or does not load (then the batch steps in
    numpy, and a warning says so)."""
    if importlib.util.find_spec("numba") is None:
        log.info("numba is not installed (pip install 'swarmlink[fast]'): the hosted physics steps on numpy arrays")
        return None
    try:
        from . import compiled
    except Exception as e:  # noqa: BLE001 (a numba this code does not know: fly on numpy)
        _not_compiled("numba did not load", e)
        return None
    return compiled if compiled.available() else None


def _not_compiled(what: str, e: BaseException) -> None:
    """A warning that the physics steps on numpy, with the gist of numba's error (the whole of it at debug)."""
    log.warning("%s; the physics steps on numpy arrays instead: %s: %s", what, type(e).__name__, _gist(e))
    log.debug("numba's error in full:\n%s", e)


def _gist(e: BaseException) -> str:
    """The innermost reason of a (nested) numba error and where it is: what follows its last "Failed in ..."."""
    lines = [x for x in (re.sub(r"\x1b\[[0-9;]*m", "", x).strip() for x in str(e).splitlines()) if x]
    failed = [k for k, x in enumerate(lines) if "Failed in " in x and x.split("Failed in ")[0] in ("", "TypingError: ")]
    inner = lines[failed[-1] + 1:failed[-1] + 3] if failed and failed[-1] + 1 < len(lines) else lines[:1]
    return " / ".join(inner)


class VehicleTag(HostedTag, label="vehicle"):
    """In a hosted process, each line a vehicle logs says which vehicle it is."""


class PhysicsBatch:
    """Vehicles sharing one `InnerLoopParams`, stepped together on fixed deadlines (eqs. 1-4, 20-23).

    `laws`: `simvehicle.compiled`, compiled for these vehicles (`compiled_laws`): rows of floats, all the steps
    due in one call; None: numpy arrays (components of arrays, a call of the laws per step)."""

    def __init__(self, vehicles: Sequence[SimVehicle], now: float, stats: LoopStats, laws: ModuleType | None = None
                 ) -> None:
        self.vehicles = tuple(vehicles)
        self.params = vehicles[0].params
        self.stats = stats
        self.next_step = now
        states = [v.join_batch() for v in vehicles]
        stacked = InnerLoopState(
            body=RigidBodyState(*(np.stack([getattr(s.body, k) for s in states]) for k in ("p", "v", "eta", "omega"))),
            eta_f=np.stack([s.eta_f for s in states]),
            eta_f_dot=np.stack([s.eta_f_dot for s in states]),
            torque=np.stack([s.torque for s in states]),
            on_ground=np.array([bool(s.on_ground) for s in states]),
            tick=states[0].tick,
        )
        winds = [v.wind for v in vehicles]
        wind = None if all(w is None for w in winds) else np.array([w or (0.0, 0.0, 0.0) for w in winds], dtype=float)
        self._jit = laws
        self.compiled = laws is not None
        if laws is not None:
            self._params_view = laws.params_view(self.params)
            self._rows = np.column_stack([stacked.body.p, stacked.body.v, stacked.body.eta, stacked.body.omega,
                                          stacked.eta_f, stacked.eta_f_dot, stacked.torque])
            self._on_ground = stacked.on_ground.copy()
            self._tick = stacked.tick
            self._wind_rows = wind
        else:
            self.state = InnerLoopComponents.from_state(stacked)
            self.wind = None if wind is None else split3(wind)

    def step(self, now: float) -> None:
        """The steps due by `now` for every vehicle, each holding its own command (zero-order hold)."""
        self.next_step = paced_deadline(now, self.next_step, self.vehicles[0].loop.max_lag_s, self.stats)
        if self.next_step > now:
            return
        eta_sp = np.array([v.command.eta_sp_rad for v in self.vehicles], dtype=float)
        thrust = np.array([v.command.thrust_n for v in self.vehicles], dtype=float)
        steps, dt = 0, self.params.physics_dt
        while self.next_step <= now:
            self.stats.lateness_s.append(now - self.next_step)
            self.next_step += dt
            steps += 1
        self.stats.steps += steps
        if self._jit is not None:
            jit = self._jit
            self._tick = jit.step_rows(self._rows, self._on_ground, eta_sp, thrust, self._wind_rows, self._tick,
                                       steps, self._params_view)
            rows = self._rows.copy()  # the vehicles' views of this wake's state, apart from the rows stepped next
            p, v, eta, omega = rows[:, jit.P], rows[:, jit.V], rows[:, jit.ETA], rows[:, jit.OMEGA]
            on_ground = self._on_ground.tolist()
        else:
            state, eta_c = self.state, split3(eta_sp)
            for _ in range(steps):
                state = inner_step_c(state, eta_c, thrust, self.params, self.wind)
            self.state = state
            b = state.body.to_state()  # (N, 3) arrays; each vehicle reads its rows
            p, v, eta, omega, on_ground = b.p, b.v, b.eta, b.omega, state.on_ground.tolist()
        for i, vehicle in enumerate(self.vehicles):
            vehicle.adopt(RigidBodyState(p[i], v[i], eta[i], omega[i]), on_ground[i])


class VehicleHost:
    """The vehicles of `ids` in one process; `tick(now)` is one wake for all of them."""

    def __init__(self, scenario: Scenario, ids: Sequence[int], now: float, loop: LoopConfig = LoopConfig(),
                 transports: TransportFactory = udp_transport, wall: float | None = None,
                 laws: ModuleType | None | str = FROM_SCENARIO, flight_log_dir: Path | None = None) -> None:
        """`laws`: what batches step by (`compiled_laws`, or None for numpy); by default, as the scenario says.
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
        groups: dict[str, list[SimVehicle]] = {}
        for v in self.vehicles:
            groups.setdefault(_batch_key(v.params), []).append(v)
        self.alone = [g[0] for g in groups.values() if len(g) == 1]
        if isinstance(laws, str):  # FROM_SCENARIO
            laws = compiled_laws(scenario, ids)
        self.batches = [PhysicsBatch(g, now, self.stats, laws) for g in groups.values() if len(g) > 1]
        for v in self.vehicles:
            v.stats = self.stats  # one wake grid, one set of figures
        self._selector = _selector_for([server for v in self.vehicles for server in v.servers])

    @property
    def physics_groups(self) -> int:
        return len(self.alone) + len(self.batches)

    def tick(self, now: float) -> None:
        for batch in self.batches:
            batch.step(now)
        for v in self.alone:
            v.step_physics(now)
        # one readiness check for every link of every vehicle, then reads only where datagrams wait
        readable = None if self._selector is None else {key.data for key, _ in self._selector.select(0)}
        for v in self.vehicles:
            VehicleTag.run(v.agent.id, v.serve, now, readable)
        self.stats.wakes += 1

    def close(self) -> None:
        if self._selector is not None:
            self._selector.close()
        for v in self.vehicles:
            v.close()


def _batch_key(params: InnerLoopParams) -> str:
    """Vehicles whose inner loops have equal parameters are stepped as one batch."""
    return repr(params)


def compiled_laws(scenario: Scenario, ids: Sequence[int]) -> ModuleType | None:
    """`simvehicle.compiled`, compiled for these vehicles, where two of them form a batch and
    `sim.compiled_physics` is on; else None (numpy). A numba that does not load or compile is a warning (None)."""
    keys = [_batch_key(inner_loop_params(scenario.agent(i).vehicle)) for i in ids]
    if not scenario.sim.compiled_physics or len(set(keys)) == len(keys):
        return None
    jit = _import_compiled()
    if jit is None:
        return None
    t0 = time.perf_counter()
    try:  # one compiled type for any parameters (`params_view`): calm, and in wind if a vehicle has wind
        jit.warm_up(wind=any(any(scenario.agent(i).vehicle.wind_n) for i in ids))
    except Exception as e:  # noqa: BLE001 (a law numba cannot compile: fly on numpy, and say so)
        _not_compiled("the physics could not be compiled", e)
        return None
    log.info("physics compiled in %.1f s (numba: from its cache after a first run)", time.perf_counter() - t0)
    return jit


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
    laws = compiled_laws(scenario, ids)  # before the clock starts, so that no step is late
    start = clock.now()
    host = VehicleHost(scenario, ids, start, loop, transports, wall=clock.wall(), laws=laws,
                       flight_log_dir=flight_log_dir)
    for v in host.vehicles:
        ep = v.endpoints
        log.info("vehicle %d up: sysid %d compid %d, listening on %s:%d, sending to %s:%d; physics %g Hz, attitude %g Hz",
                 v.agent.id, ep.system_id, ep.component_id, m.listen_host or ep.host, ep.vehicle_port,
                 m.remote_host or ep.host, ep.gcs_port, v.spec.physics_hz, v.spec.attitude_hz)
    with VehicleTag.installed(len(ids) > 1):
        if len(ids) > 1:
            log.info("hosting %d vehicles, physics in %d batch(es) and %d alone", len(ids), len(host.batches), len(host.alone))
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
    physics_hz = host.vehicles[0].spec.physics_hz * host.physics_groups
    log.info("%s", host.stats.summary(physics_hz))
    return host.stats
