"""The inner loop's cost (eqs. 1-4, 20-23) on each of its three paths, per wake of a vehicle host: `steps` physics
steps (5: a 5 ms wake at 1 kHz) of N vehicles, on floats (a vehicle alone, `FloatPhysics`: N calls per step), on
numpy arrays (`ArrayPhysics`, and `gcs sim` beyond 16 agents of a kind), and in the compiled kernel
(`CompiledPhysics`, `simvehicle.compiled.step_rows`). Medians of `--repeat` timings of `--wakes` wakes each, in
microseconds per wake, measured in this process on the law functions themselves (no sockets, no clock).

    python bench/bench_physics.py [--sizes 1,4,16,32,1000] [--wakes 200] [--repeat 5] [--steps 5]

Run it from another checkout (a copy of this file in its bench/) to compare two versions of the laws; it imports
the checkout it sits in. Prints figures; asserts nothing.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the laws of the checkout this file is in

from gcs.control.attitude import CommandFilterParams  # noqa: E402
from gcs.control.inner_loop import InnerLoopComponents, InnerLoopParams, initial_state, inner_step_c  # noqa: E402
from gcs.control.numerics import split3  # noqa: E402
from gcs.control.quadrotor import QuadrotorParams  # noqa: E402
from gcs.control.tsmc import TsmcGains  # noqa: E402

PARAMS = InnerLoopParams.from_rates(QuadrotorParams(), TsmcGains(), CommandFilterParams(), 1000.0, 500.0)


def _airborne(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Spawns 1 m up (so every branch of the step runs: not on the ground), tilted setpoints, hover-ish thrust."""
    rng = np.random.default_rng(n)
    p = np.column_stack([rng.uniform(-10, 10, n), rng.uniform(-10, 10, n), np.ones(n)])
    eta_sp = rng.uniform(-0.2, 0.2, (n, 3))
    thrust = np.full(n, 0.6 * PARAMS.model.max_thrust_n)
    return p, eta_sp, thrust


def _time(run, wakes: int, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(wakes):
            run()
        out.append((time.perf_counter() - t0) / wakes * 1e6)
    return statistics.median(out)


def floats(n: int, steps: int, wakes: int, repeat: int) -> float:
    p, eta_sp, thrust = _airborne(n)
    states = [InnerLoopComponents.from_state(initial_state(p[i])) for i in range(n)]
    inputs = [(split3(eta_sp[i]), float(thrust[i])) for i in range(n)]

    def run() -> None:
        for i, (e, t) in enumerate(inputs):
            s = states[i]
            for _ in range(steps):
                s = inner_step_c(s, e, t, PARAMS, None)
            states[i] = s
    return _time(run, wakes, repeat)


def arrays(n: int, steps: int, wakes: int, repeat: int) -> float:
    p, eta_sp, thrust = _airborne(n)
    state = [InnerLoopComponents.from_state(initial_state(p))]
    e = split3(eta_sp)

    def run() -> None:
        s = state[0]
        for _ in range(steps):
            s = inner_step_c(s, e, thrust, PARAMS, None)
        state[0] = s
    return _time(run, wakes, repeat)


def compiled(n: int, steps: int, wakes: int, repeat: int) -> float | None:
    try:
        from simvehicle import compiled as kernel
    except Exception:  # noqa: BLE001 (no numba here: no figure)
        return None
    if not kernel.available():
        return None
    kernel.warm_up()
    p, eta_sp, thrust = _airborne(n)
    s = initial_state(p)
    rows = np.column_stack([s.body.p, s.body.v, s.body.eta, s.body.omega, s.eta_f, s.eta_f_dot, s.torque])
    on_ground = np.zeros(n, dtype=bool)
    view = kernel.params_view(PARAMS)
    tick = [0]

    def run() -> None:
        tick[0] = kernel.step_rows(rows, on_ground, eta_sp, thrust, None, tick[0], steps, view)
    return _time(run, wakes, repeat)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1,4,16,32,1000")
    ap.add_argument("--wakes", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args()
    print(f"laws of {ROOT}; {args.steps} steps per wake; medians of {args.repeat} x {args.wakes} wakes; us per wake")
    print(f"{'N':>6} {'floats':>12} {'arrays':>12} {'compiled':>12}")
    for n in (int(x) for x in args.sizes.split(",")):
        wakes = max(5, args.wakes // max(1, n // 16)) if n > 16 else args.wakes
        f = floats(n, args.steps, max(5, wakes // 4) if n > 32 else wakes, args.repeat)
        a = arrays(n, args.steps, wakes, args.repeat)
        c = compiled(n, args.steps, wakes, args.repeat)
        print(f"{n:>6} {f:>12.1f} {a:>12.1f} {'-' if c is None else f'{c:.1f}':>12}")


if __name__ == "__main__":
    main()
