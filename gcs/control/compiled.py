"""The inner loop of a batch of vehicles, compiled: the float laws of `inner_step_c`, as written, compiled by
numba and looped over the vehicles, several physics steps per call.

Nothing here restates a law. The laws' float path (`numerics.SCALAR`) is registered with numba, which compiles
those same functions for floats (`register_jitable`); the two dispatchers that pick a path by the type of a
component (`ns`, and the per-axis helpers that stack a batch) are told which float function they stand for.
A batch in numpy costs ~100 us a step whatever its size (the cost of each numpy call); compiled, ~0.25 us a
vehicle and step, plus ~7 us a call. `available()` says whether numba is installed; without it the host steps its batch in numpy.

State of a batch: `state` (N, STATE_WIDTH) rows of p, v, eta, omega, eta_f, eta_f', torque (slices below) and
`on_ground` (N,) bools. Compiled once per process, on the first call (`warm_up` does it before flying).
"""
from __future__ import annotations

import dataclasses
import hashlib
import inspect
import math
import time
from collections import namedtuple
from pathlib import Path
from typing import Any

import numpy as np

from . import attitude, frames, inner_loop, numerics, quadrotor, tsmc
from .attitude import CommandFilterParams
from .inner_loop import InnerLoopComponents, InnerLoopParams
from .quadrotor import QuadrotorParams, RigidBodyComponents
from .tsmc import TsmcGains

try:
    import numba
    from numba.core import caching
    from numba.experimental import jitclass
    from numba.extending import overload, register_jitable
except ImportError:  # numba is a dependency; without it a batch steps in numpy
    numba = None

P, V, ETA, OMEGA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
ETA_F, ETA_F_DOT, TORQUE = slice(12, 15), slice(15, 18), slice(18, 21)
STATE_WIDTH = 21

# The laws compiled as written: every function the float path of `inner_step_c` calls.
LAWS = (
    frames.wrap_angle, numerics._clip, numerics._where, tsmc.sat, tsmc.surface, tsmc.tsmc_command,
    quadrotor.cross_c, quadrotor.euler_trig, quadrotor.euler_rates_c, quadrotor.body_acceleration_for_c,
    quadrotor.thrust_axis_c, quadrotor.step_c, attitude._filter_axis, attitude._filter_gain_edges,
    attitude._command_filter_floats, attitude._attitude_axis, attitude._euler_accel_floats,
    attitude.attitude_torque_c, inner_loop.inner_step_c,
)
# Dispatchers by component type, and the float function each stands for in compiled code.
FLOAT_PATHS = (
    (attitude.command_filter_step_c, attitude._command_filter_floats),
    (attitude._euler_accel_c, attitude._euler_accel_floats),
)
# Derived parameters the laws read, besides the dataclasses' fields.
_DERIVED = {quadrotor.QuadrotorParams: ("max_thrust_n",), InnerLoopParams: ("attitude_dt",)}


def available() -> bool:
    return numba is not None


def _laws_stamp() -> bytes:
    """A hash of this file and of every file a compiled law comes from: numba checks a cached kernel against its
    own file only, so a law edited elsewhere would otherwise run from a stale cache."""
    files = sorted({inspect.getfile(f) for f in LAWS + tuple(d for pair in FLOAT_PATHS for d in pair)} | {__file__})
    digest = hashlib.sha256()
    for path in files:
        digest.update(Path(path).read_bytes())
    return digest.digest()


if numba is not None:
    class _LawsStamp:
        """A cache locator for this file's kernels whose source stamp covers the laws' files (`_laws_stamp`)."""

        @classmethod
        def from_function(cls, py_func, py_file):  # noqa: ANN001, ANN206 (numba's interface)
            if Path(py_file).resolve() != Path(__file__).resolve():
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self) -> bytes:
            return _laws_stamp()

    _LOCATORS = []
    for _name in ("InTreeCacheLocator", "UserWideCacheLocator"):  # numba's own, in its order (older: _Name)
        _base = getattr(caching, _name, None) or getattr(caching, "_" + _name, None)
        if _base is not None:
            _LOCATORS.append(type("Laws" + _name, (_LawsStamp, _base), {}))
    _IMPL = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    _CACHE = bool(_LOCATORS) and isinstance(getattr(_IMPL, "_locator_classes", None), list)
    if _CACHE:  # else (a numba without these): no cache, compiled in each process
        _IMPL._locator_classes[:0] = [c for c in _LOCATORS if c not in _IMPL._locator_classes]

    @jitclass([])
    class _ScalarMath:
        """`numerics.SCALAR` in compiled code: the same functions of floats."""

        def __init__(self) -> None:
            pass

        def sin(self, x): return math.sin(x)  # noqa: E704 (one line each, as in numerics.SCALAR)
        def cos(self, x): return math.cos(x)  # noqa: E704
        def tan(self, x): return math.tan(x)  # noqa: E704
        def sqrt(self, x): return math.sqrt(x)  # noqa: E704
        def asin(self, x): return math.asin(x)  # noqa: E704
        def atan2(self, y, x): return math.atan2(y, x)  # noqa: E704
        def abs(self, x): return abs(x)  # noqa: E704
        def minimum(self, a, b): return min(a, b)  # noqa: E704
        def maximum(self, a, b): return max(a, b)  # noqa: E704
        def clip(self, x, lo, hi): return numerics._clip(x, lo, hi)  # noqa: E704
        def where(self, c, a, b): return numerics._where(c, a, b)  # noqa: E704
        def any(self, x): return bool(x)  # noqa: E704
        def copysign(self, a, b): return math.copysign(a, b)  # noqa: E704
        def exp(self, x): return math.exp(x)  # noqa: E704

    @overload(numerics.ns)
    def _ns(x):  # noqa: ANN001, ANN202 (numba types)
        if isinstance(x, (numba.types.Float, numba.types.Integer, numba.types.Boolean)):
            return lambda x: _ScalarMath()
        return None

    for _law in LAWS:
        register_jitable(_law)

    def _stands_for(floats):  # noqa: ANN001, ANN202
        def typer(*args):  # noqa: ANN002, ANN202
            return floats
        return typer

    for _dispatch, _floats in FLOAT_PATHS:
        overload(_dispatch, strict=False)(_stands_for(_floats))

    def _kernel(fn):  # noqa: ANN001, ANN202
        """Compiled, and cached on disk where a locator above finds a writable place (else each process compiles)."""
        try:
            return numba.njit(nogil=True, cache=_CACHE)(fn)
        except RuntimeError:  # "cannot cache function ...: no locator available"
            return numba.njit(nogil=True)(fn)

    @_kernel
    def _step_row(r, on_ground, sp, thrust, wind, tick, steps, params):  # noqa: ANN001, ANN202
        s = InnerLoopComponents(
            RigidBodyComponents((r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), (r[9], r[10], r[11])),
            (r[12], r[13], r[14]), (r[15], r[16], r[17]), (r[18], r[19], r[20]), on_ground, tick)
        for _ in range(steps):
            s = inner_loop.inner_step_c(s, sp, thrust, params, wind)
        (r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]), (r[9], r[10], r[11]) = s.body
        r[12], r[13], r[14] = s.eta_f
        r[15], r[16], r[17] = s.eta_f_dot
        r[18], r[19], r[20] = s.torque
        return s.on_ground

    @_kernel
    def _step_rows(state, on_ground, eta_sp, thrust, wind, tick, steps, params):  # noqa: ANN001, ANN202
        for i in range(state.shape[0]):
            sp = (eta_sp[i, 0], eta_sp[i, 1], eta_sp[i, 2])
            if wind is None:
                on_ground[i] = _step_row(state[i], on_ground[i], sp, thrust[i], None, tick, steps, params)
            else:
                w = (wind[i, 0], wind[i, 1], wind[i, 2])
                on_ground[i] = _step_row(state[i], on_ground[i], sp, thrust[i], w, tick, steps, params)
        return tick + steps


def _view_type(cls: type) -> type:
    """A named tuple of `cls`'s fields and derived parameters, kept as a module global of this name (numba's cache
    finds a type by its module and name)."""
    names = tuple(f.name for f in dataclasses.fields(cls)) + _DERIVED.get(cls, ())
    view = namedtuple(cls.__name__ + "View", names, module=__name__)
    globals()[view.__name__] = view
    return view


_VIEWS = {cls: _view_type(cls) for cls in (InnerLoopParams, QuadrotorParams, TsmcGains, CommandFilterParams)}


def params_view(obj: Any) -> Any:
    """Frozen parameter dataclasses as named tuples of the same names (what compiled code can read), with every
    number a float but for whole-number fields (`attitude_every`): one compiled type for any parameters."""
    if dataclasses.is_dataclass(obj):
        view = _VIEWS[type(obj)]
        whole = {f.name for f in dataclasses.fields(obj) if f.type in ("int", int)}
        return view(*(int(getattr(obj, n)) if n in whole else params_view(getattr(obj, n)) for n in view._fields))
    if isinstance(obj, tuple):
        return tuple(float(x) for x in obj)
    if isinstance(obj, (int, float)) and not isinstance(obj, bool):
        return float(obj)
    return obj


def step_rows(state: np.ndarray, on_ground: np.ndarray, eta_sp: np.ndarray, thrust: np.ndarray,
              wind: np.ndarray | None, tick: int, steps: int, params: Any) -> int:
    """`steps` physics steps of every row, in place (eqs. 1-4, 20-23); each row holds its own command (eta_sp
    (N, 3), thrust (N,), N) and wind ((N, 3) or None). `params`: `params_view(InnerLoopParams)`. Returns the
    tick after the steps."""
    return _step_rows(state, on_ground, eta_sp, thrust, wind, tick, steps, params)


def warm_up(params: Any | None = None, wind: bool = False) -> float:
    """Compile (steps of a scratch row) for parameters of these types, by default any `params_view`, calm and, with
    `wind`, in wind too; returns the seconds it took (~3 s the first time, ~0.3 s from numba's cache, nothing once
    compiled in the process)."""
    if params is None:
        params = params_view(InnerLoopParams.from_rates(QuadrotorParams(), TsmcGains(), CommandFilterParams(),
                                                        1000.0, 500.0))
    t0 = time.perf_counter()
    for w in (None, np.zeros((1, 3))) if wind else (None,):
        step_rows(np.zeros((1, STATE_WIDTH)), np.ones(1, dtype=bool), np.zeros((1, 3)), np.zeros(1), w, 0, 1, params)
    return time.perf_counter() - t0
