"""The compiled inner loop is the laws as written: the same numbers as the numpy batch and the float path, for
any parameters, with wind and ground contact, in any split of the steps into calls; its cache follows the laws'
files, and a law numba cannot compile flies on numpy."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from simvehicle import compiled
from gcs.control.attitude import CommandFilterParams
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, inner_step_c
from gcs.control.quadrotor import QuadrotorParams, RigidBodyComponents
from gcs.control.tsmc import TsmcGains

pytestmark = pytest.mark.skipif(not compiled.available(), reason="numba is not installed")

PARAMS = InnerLoopParams.from_rates(QuadrotorParams(), TsmcGains(2.0, 0.5, 5.0, 0.1, 1e-3), CommandFilterParams(),
                                    1000.0, 500.0)


def _rows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    rows = np.zeros((n, compiled.STATE_WIDTH))
    rows[:, compiled.P] = rng.uniform(-3, 3, (n, 3))
    rows[:, 2] = rng.uniform(0.2, 2.0, n)
    rows[:, compiled.V] = rng.normal(0, 0.5, (n, 3))
    rows[:, compiled.ETA] = rng.normal(0, 0.3, (n, 3))
    rows[:, compiled.OMEGA] = rng.normal(0, 0.5, (n, 3))
    rows[:, compiled.ETA_F] = rng.normal(0, 0.3, (n, 3))
    on_ground = np.zeros(n, dtype=bool)
    rows[0, 2], rows[0, 3:12], on_ground[0] = 0.0, 0.0, True  # one resting on the ground
    return rows, on_ground


def _numpy_batch(rows, on_ground, eta_sp, thrust, wind, steps, params):
    col = lambda sl: tuple(rows[:, sl].T.copy())  # noqa: E731
    s = InnerLoopComponents(RigidBodyComponents(col(compiled.P), col(compiled.V), col(compiled.ETA),
                                                col(compiled.OMEGA)),
                            col(compiled.ETA_F), col(compiled.ETA_F_DOT), col(compiled.TORQUE), on_ground.copy(), 0)
    for _ in range(steps):
        s = inner_step_c(s, tuple(eta_sp.T.copy()), thrust, params, None if wind is None else tuple(wind.T.copy()))
    out = np.column_stack([*s.body.p, *s.body.v, *s.body.eta, *s.body.omega, *s.eta_f, *s.eta_f_dot, *s.torque])
    return out, np.asarray(s.on_ground)


@pytest.mark.parametrize("with_wind", [False, True], ids=["calm", "wind"])
def test_rows_step_as_the_numpy_batch(with_wind):
    rng = np.random.default_rng(7)
    rows, on_ground = _rows(rng, 12)
    eta_sp, thrust = rng.normal(0, 0.4, (12, 3)), rng.uniform(0.0, 30.0, 12)
    thrust[0] = 10.0  # below m g: the grounded one stays down
    wind = rng.normal(0, 0.8, (12, 3)) if with_wind else None
    want, want_ground = _numpy_batch(rows, on_ground, eta_sp, thrust, wind, 400, PARAMS)
    got, got_ground = rows.copy(), on_ground.copy()
    tick = compiled.step_rows(got, got_ground, eta_sp, thrust, wind, 0, 400, compiled.params_view(PARAMS))
    assert tick == 400
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert (got_ground == want_ground).all() and got_ground[0]
    assert np.abs(got - rows).max() > 0.1  # they moved


def test_one_row_steps_as_the_float_path():
    rng = np.random.default_rng(3)
    rows, on_ground = _rows(rng, 2)
    r = rows[1]
    s = InnerLoopComponents(RigidBodyComponents(tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9]), tuple(r[9:12])),
                            tuple(r[12:15]), tuple(r[15:18]), tuple(r[18:21]), False, 0)
    for _ in range(250):
        s = inner_step_c(s, (0.1, -0.2, 0.3), 18.0, PARAMS, None)
    compiled.step_rows(rows, on_ground, np.array([[0.0] * 3, [0.1, -0.2, 0.3]]), np.array([0.0, 18.0]), None, 0, 250,
                       compiled.params_view(PARAMS))
    np.testing.assert_allclose(rows[1, compiled.P], s.body.p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[1, compiled.TORQUE], s.torque, rtol=0, atol=1e-12)


def test_other_parameters_give_their_own_numbers_with_the_one_compiled_type():
    heavy = replace(PARAMS, model=replace(PARAMS.model, mass_kg=2, inertia_kgm2=(5e-3, 5e-3, 9e-3)))  # an int mass
    view = compiled.params_view(heavy)
    assert isinstance(view.model.mass_kg, float) and isinstance(view.attitude_every, int)
    assert view.model.max_thrust_n == heavy.model.max_thrust_n and view.attitude_dt == heavy.attitude_dt
    rng = np.random.default_rng(5)
    rows, on_ground = _rows(rng, 4)
    eta_sp, thrust = rng.normal(0, 0.3, (4, 3)), rng.uniform(10.0, 30.0, 4)
    compiled.warm_up()
    before = len(compiled._step_rows.signatures)
    want, _ = _numpy_batch(rows, on_ground, eta_sp, thrust, None, 100, heavy)
    compiled.step_rows(rows, on_ground, eta_sp, thrust, None, 0, 100, view)
    np.testing.assert_allclose(rows, want, rtol=0, atol=1e-12)
    assert len(compiled._step_rows.signatures) == before  # no compile for these parameters


def test_steps_split_over_calls_keep_the_attitude_phase():
    """The attitude law runs every `attitude_every` physics steps, counted across calls by the tick."""
    rng = np.random.default_rng(11)
    rows, on_ground = _rows(rng, 3)
    eta_sp, thrust = rng.normal(0, 0.4, (3, 3)), rng.uniform(15.0, 25.0, 3)
    want, _ = _numpy_batch(rows, on_ground, eta_sp, thrust, None, 7, PARAMS)
    view, tick = compiled.params_view(PARAMS), 0
    for steps in (1, 2, 1, 3):
        tick = compiled.step_rows(rows, on_ground, eta_sp, thrust, None, tick, steps, view)
    assert tick == 7 and PARAMS.attitude_every == 2
    np.testing.assert_allclose(rows, want, rtol=0, atol=1e-12)


PROBE_CACHE = """
from simvehicle import compiled
compiled.warm_up()
stats = compiled._step_rows.stats
print(len(stats.cache_hits), len(stats.cache_misses))
"""

PROBE_FLIGHT = """
import logging, sys
from gcs.mavlink.memory import MemoryTransport
from gcs.scenario import load_scenario
from simvehicle.host import run
logging.basicConfig(level=logging.WARNING, stream=sys.stderr)

class Clock:
    t = 0.0
    def now(self): return self.t
    def wall(self): return 1.7e9 + self.t
    def sleep_until(self, t): self.t = max(self.t, t)

class Stop:
    def __init__(self, clock): self.clock = clock
    def is_set(self): return self.clock.t >= 0.1

clock = Clock()
stats = run(load_scenario(sys.argv[1], ["mavlink.gcs_link=false"]), (1, 2, 3), Stop(clock), clock,
            transports=lambda _: MemoryTransport())
print(stats.steps)
"""


def _package_copy(tmp_path: Path) -> Path:
    root = Path(compiled.__file__).resolve().parents[1]
    copy = tmp_path / "src"
    for package in ("gcs", "simvehicle"):
        shutil.copytree(root / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def _python(copy: Path, code: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(copy)}
    return subprocess.run([sys.executable, "-c", code, *args], cwd=copy, capture_output=True, text=True, check=True,
                          env=env, timeout=120)


@pytest.mark.integration  # starts a Python process
def test_numba_recompiles_when_a_law_changes_and_reads_its_cache_otherwise(tmp_path):
    copy = _package_copy(tmp_path)
    assert _python(copy, PROBE_CACHE).stdout.split() == ["0", "1"]  # compiled
    assert _python(copy, PROBE_CACHE).stdout.split() == ["1", "0"]  # from the cache
    with open(copy / "gcs" / "control" / "tsmc.py", "a") as f:  # any edit of the math package
        f.write("\n# an edit\n")
    assert _python(copy, PROBE_CACHE).stdout.split() == ["0", "1"]  # compiled again
    stamp = compiled.laws_stamp()
    assert stamp == compiled.laws_stamp() and 0 <= stamp < 2 ** 63


@pytest.mark.integration  # starts a Python process
def test_a_law_numba_cannot_compile_flies_on_numpy_and_says_why(tmp_path):
    copy = _package_copy(tmp_path)
    tsmc = copy / "gcs" / "control" / "tsmc.py"
    text = tsmc.read_text().replace("return ns(x).clip(x, -1.0, 1.0)", "return _unlisted(ns(x).clip(x, -1.0, 1.0))")
    tsmc.write_text(text + "\n\ndef _unlisted(x):\n    return x\n")
    config = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
    out = _python(copy, PROBE_FLIGHT, str(config))
    assert "the physics could not be compiled; the physics steps on numpy arrays instead: TypingError" in out.stderr
    assert "_unlisted" in out.stderr  # the gist of numba's error names the function it could not compile
    assert int(out.stdout) > 90  # and the vehicles flew: 0.1 s at 1 kHz


def test_the_compiled_math_namespace_has_every_function_of_the_float_one():
    """`ns` in compiled code stands for `numerics.SCALAR`: a function the laws may call on floats is in both."""
    from gcs.control import numerics
    names = set(compiled._ScalarMath.class_type.jit_methods) - {"__init__"}
    assert names == set(vars(numerics.SCALAR))
