"""The inner loop of a batch of vehicles, compiled: the float laws of `inner_step_c`, as written, compiled by
numba and looped over the vehicles, several physics steps per call.

Nothing here restates a law. Each law module lists its float laws (`FLOAT_LAWS`: the functions of components that
`inner_step_c` calls), which are registered with numba and compiled as written for floats (`register_jitable`);
`numerics.ns`, which picks the namespace of a component by its type, is told that a float's is `numerics.SCALAR`
(compiled as `_ScalarMath`).
A batch in numpy costs about the same per step whatever its size (the cost of each numpy call); compiled, it
costs per vehicle and step, plus a little per call (figures: bench/bench_simvehicle.py, docs/benchmarks.md).
Without numba (`available()`) the host steps its batch in numpy.

State of a batch: `state` (N, STATE_WIDTH) rows of p, v, eta, omega, eta_f, eta_f', torque (slices below) and
`on_ground` (N,) bools. Compiled once per process on the first call (`warm_up` does it before flying), and
cached on disk by numba: the kernel closes over a hash of the math package's files (`laws_stamp`), which numba
keys its cache on, so a law edited anywhere in `gcs/control` recompiles.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
from collections import namedtuple
from pathlib import Path
from typing import Any

import numpy as np

import gcs.control
from gcs.control import attitude, frames, inner_loop, numerics, quadrotor, tsmc
from gcs.control.attitude import CommandFilterParams
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams
from gcs.control.quadrotor import QuadrotorParams, RigidBodyComponents
from gcs.control.tsmc import TsmcGains

try:
    import numba
    from numba.experimental import jitclass
    from numba.extending import overload, register_jitable
except ImportError:  # numba is a dependency; without it a batch steps in numpy
    numba = None

P, V, ETA, OMEGA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
ETA_F, ETA_F_DOT, TORQUE = slice(12, 15), slice(15, 18), slice(18, 21)
STATE_WIDTH = 21

# The laws compiled as written: every law module lists its float laws (`FLOAT_LAWS`), all that `inner_step_c` calls.
LAW_MODULES = (numerics, frames, tsmc, quadrotor, attitude, inner_loop)
LAWS = tuple(law for module in LAW_MODULES for law in module.FLOAT_LAWS)
# Derived parameters the laws read, besides the dataclasses' fields.
_DERIVED = {quadrotor.QuadrotorParams: ("max_thrust_n",), InnerLoopParams: ("attitude_dt",)}


def available() -> bool:
    return numba is not None


def laws_stamp() -> int:
    """A hash of every file of the math package (`gcs/control`) and of this one. numba checks a cached kernel
    against the kernel's own file only, and freezes the globals a law reads when it compiles, so the kernel
    closes over this number: numba keys its cache on a kernel's closure too."""
    files = sorted(Path(gcs.control.__file__).parent.glob("*.py")) + [Path(__file__)]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return int.from_bytes(digest.digest()[:8], "little") >> 1  # an int64 for numba


if numba is not None:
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
        def clip(self, x, lo, hi): return numerics.clip_scalar(x, lo, hi)  # noqa: E704
        def where(self, c, a, b): return numerics.where_scalar(c, a, b)  # noqa: E704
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

    def _step_row(r, on_ground, sp, thrust, wind, tick, steps, params):  # noqa: ANN001, ANN202
        """One vehicle's row, `steps` physics steps (compiled inline into the kernel below)."""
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

    register_jitable(_step_row)

    def _kernel(stamp: int):  # noqa: ANN202
        def step_rows(state, on_ground, eta_sp, thrust, wind, tick, steps, params):  # noqa: ANN001, ANN202
            for i in range(state.shape[0]):
                sp = (eta_sp[i, 0], eta_sp[i, 1], eta_sp[i, 2])
                if wind is None:
                    on_ground[i] = _step_row(state[i], on_ground[i], sp, thrust[i], None, tick, steps, params)
                else:
                    w = (wind[i, 0], wind[i, 1], wind[i, 2])
                    on_ground[i] = _step_row(state[i], on_ground[i], sp, thrust[i], w, tick, steps, params)
            return tick + steps + 0 * stamp  # the stamp is in the closure: numba's cache key

        try:
            return numba.njit(nogil=True, cache=True)(step_rows)
        except RuntimeError:  # "cannot cache function ...: no locator available": compiled in each process
            return numba.njit(nogil=True)(step_rows)

    _step_rows = _kernel(laws_stamp())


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


def warm_up(params: Any | None = None, wind: bool = False) -> None:
    """Compile (steps of a scratch row) for parameters of these types, by default any `params_view`, calm and, with
    `wind`, in wind too: ~3 s the first time, ~0.3 s from numba's cache, nothing once compiled in the process."""
    if params is None:
        params = params_view(InnerLoopParams.from_rates(QuadrotorParams(), TsmcGains(), CommandFilterParams(),
                                                        1000.0, 500.0))
    for w in (None, np.zeros((1, 3))) if wind else (None,):
        step_rows(np.zeros((1, STATE_WIDTH)), np.ones(1, dtype=bool), np.zeros((1, 3)), np.zeros(1), w, 0, 1, params)
