"""Many vehicles in one process: the batched physics is the single vehicle's law, every vehicle keeps its own
links and state machine, and the wake grid is shared."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import Px4Mode
from gcs.scenario import load_scenario
from gcs.scenario.ids import id_list
from simvehicle.host import VehicleHost, run
from simvehicle.physics import ArrayPhysics, CompiledPhysics, FloatPhysics
from simvehicle.setpoints import parse_attitude_target

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def memory(_endpoints) -> MemoryTransport:
    return MemoryTransport()


def _fly(vehicles, tick, t_end: float, q=(0.99904822, 0.04361939, 0.0, 0.0), thrust=0.62):
    for v in vehicles:
        v.fsm.on_setpoint(parse_attitude_target(7, q, thrust, 0.0))
        v.fsm.request_arm(0.0, True)
        assert v.fsm.request_mode(0.0, Px4Mode.OFFBOARD) == 0
    t = 0.0
    while t < t_end:
        t = round(t + 0.005, 9)
        for v in vehicles:
            v.fsm.on_setpoint(parse_attitude_target(7, q, thrust, t))
        tick(t)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_a_batch_flies_exactly_as_each_vehicle_alone(compiled):
    """The three implementations of the physics are one law: a batch (compiled, or numpy) and each vehicle alone
    on floats, in a host of its own, fly the same 2 s to 1e-9 m."""
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false", "vehicle.wind_n=[0.2, 0.0, 0.0]",
                                f"sim.compiled_physics={str(compiled).lower()}"])
    alone = [VehicleHost(sc, (i,), now=0.0, transports=memory) for i in sc.ids]
    host = VehicleHost(sc, sc.ids, now=0.0, transports=memory)
    try:
        assert [type(p) for p in host.physics] == [CompiledPhysics if compiled else ArrayPhysics]
        assert all([type(p) for p in h.physics] == [FloatPhysics] for h in alone)
        _fly([h.vehicles[0] for h in alone], lambda t: [h.tick(t) for h in alone], 2.0)
        _fly(host.vehicles, host.tick, 2.0)
        for a, b in zip((h.vehicles[0] for h in alone), host.vehicles):
            assert a.body.p[2] > 0.5  # it flew
            for k in ("p", "v", "eta", "omega"):
                np.testing.assert_allclose(getattr(b.body, k), getattr(a.body, k), rtol=0, atol=1e-9)
            assert b.fsm.mode == a.fsm.mode and b.snapshot().time_boot_ms == a.snapshot().time_boot_ms
        assert host.stats.steps == 2001 and host.stats.wakes == 400
    finally:
        for h in alone:
            h.close()
        host.close()


def test_each_hosted_vehicle_keeps_its_own_identity_and_links():
    sc = load_scenario(CONFIG)
    host = VehicleHost(sc, (2, 4), now=0.0, transports=memory)
    try:
        eps = [v.endpoints for v in host.vehicles]
        assert [e.system_id for e in eps] == [2, 4]
        assert eps[0].vehicle_port != eps[1].vehicle_port
        assert all(len(v.servers) == 2 for v in host.vehicles)  # onboard + GCS link each
        host.vehicles[0].fsm.request_arm(0.0, True)
        host.tick(0.005)
        assert host.vehicles[0].fsm.armed and not host.vehicles[1].fsm.armed
    finally:
        host.close()


@pytest.mark.integration  # starts a Python process
def test_a_vehicle_alone_never_imports_numba():
    """numba costs ~0.2 s and ~70 MB a process: only a host that compiles a batch imports it."""
    probe = "\n".join([
        "import sys",
        "from gcs.mavlink.memory import MemoryTransport",
        "from gcs.scenario import load_scenario",
        "from simvehicle.host import VehicleHost",
        f"sc = load_scenario({str(CONFIG)!r}, ['mavlink.gcs_link=false'])",
        "VehicleHost(sc, (1,), 0.0, transports=lambda _: MemoryTransport()).close()",
        "print('numba' in sys.modules)",
    ])
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


def test_different_airframes_are_batched_apart():
    sc = load_scenario(CONFIG, ["agents.1.vehicle.mass_kg=2.0", "mavlink.gcs_link=false"])
    host = VehicleHost(sc, sc.ids, now=0.0, transports=memory)
    try:
        assert [type(p) for p in host.physics] == [CompiledPhysics, FloatPhysics]  # 1, 3, 4 in a batch; 2 alone
        assert [[v.agent.id for v in p.vehicles] for p in host.physics] == [[1, 3, 4], [2]]
    finally:
        host.close()


class FakeClock:
    def __init__(self, stop_at: float, stop) -> None:
        self.t, self.stop_at, self.stop = 0.0, stop_at, stop

    def now(self) -> float:
        return self.t

    def wall(self) -> float:
        return 1.7e9 + self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)
        if self.t >= self.stop_at:
            self.stop.set()


class Flag:
    def __init__(self) -> None:
        self.v = False

    def set(self) -> None:
        self.v = True

    def is_set(self) -> bool:
        return self.v


def test_run_hosts_the_ids_on_one_wake_grid():
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    stop = Flag()
    stats = run(sc, (1, 2, 3), stop, FakeClock(1.0, stop), transports=memory)
    # wakes at 0, 5 ms, ..., 995 ms; one batch of three steps on deadlines 0, 1 ms, ..., 995 ms
    assert stats.wakes == 200 and abs(stats.steps - 996) <= 1 and stats.resyncs == 0


@pytest.mark.parametrize("text, ids", [("1-4", (1, 2, 3, 4)), ("1,3,5-6", (1, 3, 5, 6)), ("2,2,1-2", (2, 1))])
def test_id_lists(text, ids):
    assert id_list(text) == ids


@pytest.mark.parametrize("text", ["", "a-3", "4-1", "1,,x"])
def test_bad_id_lists_say_what_was_expected(text):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError):
        id_list(text)



def test_a_law_that_does_not_compile_flies_on_numpy_and_says_so(monkeypatch, caplog):
    from simvehicle import compiled

    def broken(**_):
        raise TypeError("Failed in nopython mode pipeline\nUntyped global name 'new_law'")

    monkeypatch.setattr(compiled, "warm_up", broken)
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    stop = Flag()
    with caplog.at_level("WARNING", logger="simvehicle.host"):
        stats = run(sc, (1, 2, 3), stop, FakeClock(0.2, stop), transports=memory)
    assert ("the physics could not be compiled; the physics steps on numpy arrays instead: TypeError: Untyped global"
            " name 'new_law'") in caplog.text
    assert stats.steps > 150 and stats.resyncs == 0
