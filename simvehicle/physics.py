"""The physics of a host's vehicles (eqs. 1-4 with the attitude TSMC of eqs. 20-23): one interface, three
implementations, chosen once where the host is built (`physics_for`).

    FloatPhysics     one vehicle, on floats: the one inner-loop law (`inner_step_c`) over float components
    ArrayPhysics     vehicles with equal inner-loop parameters, in numpy: the same law over components of arrays
    CompiledPhysics  the same batch in the numba kernel (`simvehicle.compiled`: the law's float functions, compiled,
                     looped over the vehicles, all the steps of a wake in one call)

Each `step(now)` runs the steps due by `now` on fixed deadlines (`next += dt`, resynchronised past `max_lag_s`,
`StepClock`), each vehicle holding its own command (zero-order hold), and hands every vehicle its body afterwards
(`SimVehicle.adopt`). Whether a batch is compiled is decided before the clock starts (`choose_physics`: numba costs
a start-up, and a compile must not make the first steps late).
"""
from __future__ import annotations

import importlib.util
import logging
import re
import time
from dataclasses import dataclass
from types import ModuleType
from collections import deque
from typing import Protocol, Sequence

import numpy as np

from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, InnerLoopState, inner_step_c
from gcs.control.numerics import split3
from gcs.control.quadrotor import RigidBodyState
from gcs.scenario.model import Scenario, VehicleSpec

log = logging.getLogger(__name__)


def inner_loop_params(spec: VehicleSpec) -> InnerLoopParams:
    """The inner loop a vehicle of this spec runs (eqs. 1-4, 20-23)."""
    return InnerLoopParams.from_rates(spec.model, spec.attitude_gains, spec.command_filter, spec.physics_hz,
                                      spec.attitude_hz)


class StepStats(Protocol):
    """What the physics counts in its host's loop statistics."""

    steps: int
    resyncs: int
    lateness_s: deque  # per step: time computed - its deadline


class Command(Protocol):
    eta_sp_rad: np.ndarray
    thrust_n: float


class Stepped(Protocol):
    """What the physics reads of a vehicle (`SimVehicle`), and the body it hands back every wake."""

    params: InnerLoopParams
    wind: tuple[float, float, float] | None
    command: Command  # what the inner loop tracks this wake

    def initial_state(self) -> InnerLoopState: ...

    def adopt(self, body: RigidBodyState, on_ground: bool) -> None: ...


class StepClock:
    """Physics deadlines on a fixed grid (`next += dt`, never a variable dt); further behind than `max_lag_s`, the
    grid resynchronises to now (logged and counted) instead of spiralling. Every step's lateness is recorded."""

    def __init__(self, now: float, dt: float, max_lag_s: float, stats: StepStats) -> None:
        self.next_step, self.dt, self.max_lag_s, self.stats = now, dt, max_lag_s, stats

    def due(self, now: float) -> int:
        """How many steps are due by `now` (the deadlines move past them)."""
        lag = now - self.next_step
        if lag > self.max_lag_s:
            log.warning("fell %.3f s behind the physics deadline; resynchronising", lag)
            self.stats.resyncs += 1
            self.next_step = now
        steps = 0
        while self.next_step <= now:
            self.stats.lateness_s.append(now - self.next_step)
            self.next_step += self.dt
            steps += 1
        self.stats.steps += steps
        return steps


class Physics(Protocol):
    """The bodies of some vehicles of a host, stepped together."""

    vehicles: tuple[Stepped, ...]
    clock: StepClock

    def step(self, now: float) -> None:
        """The steps due by `now`; then every vehicle adopts its body."""


class FloatPhysics:
    """One vehicle, on floats."""

    def __init__(self, vehicle: Stepped, clock: StepClock) -> None:
        self.vehicles = (vehicle,)
        self.params = vehicle.params
        self.clock = clock
        self.state = InnerLoopComponents.from_state(vehicle.initial_state())

    def step(self, now: float) -> None:
        steps = self.clock.due(now)
        if not steps:
            return
        (vehicle,) = self.vehicles
        thrust, eta_sp = float(vehicle.command.thrust_n), split3(vehicle.command.eta_sp_rad)
        state = self.state
        for _ in range(steps):
            state = inner_step_c(state, eta_sp, thrust, self.params, vehicle.wind)
        self.state = state
        vehicle.adopt(state.body.to_state(), bool(state.on_ground))


def _stacked(vehicles: Sequence[Stepped]) -> InnerLoopState:
    states = [v.initial_state() for v in vehicles]
    return InnerLoopState(
        body=RigidBodyState(*(np.stack([getattr(s.body, k) for s in states]) for k in ("p", "v", "eta", "omega"))),
        eta_f=np.stack([s.eta_f for s in states]),
        eta_f_dot=np.stack([s.eta_f_dot for s in states]),
        torque=np.stack([s.torque for s in states]),
        on_ground=np.array([bool(s.on_ground) for s in states]),
        tick=states[0].tick,
    )


def _wind_rows(vehicles: Sequence[Stepped]) -> np.ndarray | None:
    winds = [v.wind for v in vehicles]
    return None if all(w is None for w in winds) else np.array([w or (0.0, 0.0, 0.0) for w in winds], dtype=float)


def _commands(vehicles: Sequence[Stepped]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) attitude setpoints and (N,) thrusts: what each vehicle tracks this wake."""
    return (np.array([v.command.eta_sp_rad for v in vehicles], dtype=float),
            np.array([v.command.thrust_n for v in vehicles], dtype=float))


class ArrayPhysics:
    """A batch in numpy: components of arrays, a call of the laws per step (about the same cost for 2 vehicles as
    for 32)."""

    def __init__(self, vehicles: Sequence[Stepped], clock: StepClock) -> None:
        self.vehicles = tuple(vehicles)
        self.params = vehicles[0].params
        self.clock = clock
        self.state = InnerLoopComponents.from_state(_stacked(vehicles))
        wind = _wind_rows(vehicles)
        self.wind = None if wind is None else split3(wind)

    def step(self, now: float) -> None:
        steps = self.clock.due(now)
        if not steps:
            return
        eta_sp, thrust = _commands(self.vehicles)
        state, eta_c = self.state, split3(eta_sp)
        for _ in range(steps):
            state = inner_step_c(state, eta_c, thrust, self.params, self.wind)
        self.state = state
        b = state.body.to_state()  # (N, 3) arrays; each vehicle reads its rows
        on_ground = state.on_ground.tolist()
        for i, vehicle in enumerate(self.vehicles):
            vehicle.adopt(RigidBodyState(b.p[i], b.v[i], b.eta[i], b.omega[i]), on_ground[i])


class CompiledPhysics:
    """A batch in the numba kernel: rows of floats (`simvehicle.compiled`), all the steps of a wake in one call."""

    def __init__(self, vehicles: Sequence[Stepped], clock: StepClock, kernel: ModuleType) -> None:
        self.vehicles = tuple(vehicles)
        self.params = vehicles[0].params
        self.clock = clock
        self.kernel = kernel
        s = _stacked(vehicles)
        self._params_view = kernel.params_view(self.params)
        self._rows = np.column_stack([s.body.p, s.body.v, s.body.eta, s.body.omega, s.eta_f, s.eta_f_dot, s.torque])
        self._on_ground = s.on_ground.copy()
        self._tick = s.tick
        self._wind_rows = _wind_rows(vehicles)

    def step(self, now: float) -> None:
        steps = self.clock.due(now)
        if not steps:
            return
        eta_sp, thrust = _commands(self.vehicles)
        k = self.kernel
        self._tick = k.step_rows(self._rows, self._on_ground, eta_sp, thrust, self._wind_rows, self._tick, steps,
                                 self._params_view)
        rows = self._rows.copy()  # the vehicles' views of this wake's state, apart from the rows stepped next
        p, v, eta, omega = rows[:, k.P], rows[:, k.V], rows[:, k.ETA], rows[:, k.OMEGA]
        on_ground = self._on_ground.tolist()
        for i, vehicle in enumerate(self.vehicles):
            vehicle.adopt(RigidBodyState(p[i], v[i], eta[i], omega[i]), on_ground[i])


@dataclass(frozen=True, kw_only=True)
class PhysicsChoice:
    """How a host's batches step: `kernel` the compiled laws (`simvehicle.compiled`, compiled), or None: numpy."""

    kernel: ModuleType | None


def batch_key(params: InnerLoopParams) -> str:
    """Vehicles whose inner loops have equal parameters are stepped as one batch."""
    return repr(params)


def physics_for(vehicles: Sequence[Stepped], choice: PhysicsChoice, *, now: float, max_lag_s: float,
                stats: StepStats) -> list[Physics]:
    """The physics of a host: a batch per set of equal inner-loop parameters (compiled or numpy, as chosen), a
    vehicle alone in its set on floats; each on its own deadlines from `now`, in the order of the vehicles."""
    groups: dict[str, list[Stepped]] = {}
    for v in vehicles:
        groups.setdefault(batch_key(v.params), []).append(v)
    out: list[Physics] = []
    for group in groups.values():
        clock = StepClock(now, group[0].params.physics_dt, max_lag_s, stats)
        if len(group) == 1:
            out.append(FloatPhysics(group[0], clock))
        elif choice.kernel is not None:
            out.append(CompiledPhysics(group, clock, choice.kernel))
        else:
            out.append(ArrayPhysics(group, clock))
    return out


def choose_physics(scenario: Scenario, ids: Sequence[int]) -> PhysicsChoice:
    """Compiled where two of these vehicles form a batch and `sim.compiled_physics` is on, else numpy; a numba
    that does not load or compile is a warning (numpy). Compiles now, before any clock starts."""
    keys = [batch_key(inner_loop_params(scenario.agent(i).vehicle)) for i in ids]
    if not scenario.sim.compiled_physics or len(set(keys)) == len(keys):
        return PhysicsChoice(kernel=None)
    kernel = _import_compiled()
    if kernel is None:
        return PhysicsChoice(kernel=None)
    t0 = time.perf_counter()
    try:  # one compiled type for any parameters (`params_view`): calm, and in wind if a vehicle has wind
        kernel.warm_up(wind=any(any(scenario.agent(i).vehicle.wind_n) for i in ids))
    except Exception as e:  # noqa: BLE001 (a law numba cannot compile: fly on numpy, and say so)
        _not_compiled("the physics could not be compiled", e)
        return PhysicsChoice(kernel=None)
    log.info("physics compiled in %.1f s (numba: from its cache after a first run)", time.perf_counter() - t0)
    return PhysicsChoice(kernel=kernel)


def _import_compiled() -> ModuleType | None:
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
