"""The vehicle loop driven by an injected clock: fixed-step pacing, resync, telemetry frames, noise."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.control.frames import enu_to_ned
from gcs.control.quadrotor import RigidBodyState
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import Px4Mode
from gcs.scenario import load_scenario
from simvehicle.setpoints import parse_attitude_target
from simvehicle.host import VehicleHost, run
from simvehicle.vehicle import LoopConfig


CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def wall(self) -> float:
        return 1.7e9 + self.t

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


def memory(_endpoints) -> MemoryTransport:
    return MemoryTransport()


def _host(*overrides: str) -> VehicleHost:
    """A host of one vehicle (agent 2's), as `simvehicle --id 2` runs it, on in-memory links."""
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false", *overrides])
    return VehicleHost(sc, (2,), now=0.0, transports=memory)


def test_steps_follow_fixed_deadlines_whatever_the_wake_pattern() -> None:
    host = _host()
    try:
        rng = np.random.default_rng(1)
        t = 0.0
        for _ in range(300):
            t += rng.uniform(0.0, 0.009)
            host.tick(t)
        assert host.stats.steps == int(np.floor(t / 1e-3 + 1e-9)) + 1  # steps at 0, 1 ms, 2 ms, ... <= t
        assert host.stats.resyncs == 0
        host.tick(t + 2.0)  # stalled for 2 s: resynchronise rather than run 2000 steps
        assert host.stats.resyncs == 1 and host.physics[0].clock.next_step == pytest.approx(t + 2.0 + 1e-3)
    finally:
        host.close()


def test_telemetry_is_local_ned_about_the_spawn_point() -> None:
    host = _host()
    v = host.vehicles[0]
    try:
        host.tick(0.0)
        s = v.snapshot()
        np.testing.assert_allclose(s.p_ned_m, 0.0)
        np.testing.assert_allclose(s.q_ned_frd, [np.sqrt(0.5), 0, 0, np.sqrt(0.5)], atol=1e-12)  # facing East
        spawn = np.array(v.agent.spawn_m)
        assert s.lat_deg > v.home.lat_deg  # agent 2 spawns north of the leader's start
        # Armed in OFFBOARD with a climb setpoint: the reported NED position follows the ENU body.
        v.fsm.on_setpoint(parse_attitude_target(7, (1.0, 0, 0, 0), 0.7, 0.0))
        v.fsm.request_arm(0.0, True)
        assert v.fsm.request_mode(0.0, Px4Mode.OFFBOARD) == 0
        for k in range(1, 200):
            v.fsm.on_setpoint(parse_attitude_target(7, (1.0, 0, 0, 0), 0.7, k * 0.005))
            host.tick(k * 0.005)
        s = v.snapshot()
        assert v.body.p[2] > 0.5
        np.testing.assert_allclose(s.p_ned_m, enu_to_ned(v.body.p - spawn))
        assert s.height_m == pytest.approx(v.body.p[2])
    finally:
        host.close()


def test_sensor_noise_reaches_telemetry_only() -> None:
    host = _host("vehicle.noise.position_m=0.01")
    v = host.vehicles[0]
    try:
        samples = []
        for k in range(200):  # one snapshot per wake, fresh noise each wake
            host.tick(k * v.loop.wake_period_s)
            samples.append(v.snapshot().p_ned_m)
        samples = np.array(samples)
        assert 0.005 < samples.std() < 0.02
        np.testing.assert_allclose(v.body.p, v.agent.spawn_m)  # the truth is untouched
    finally:
        host.close()


def test_run_stops_on_the_flag_with_a_fake_clock() -> None:
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    clock = FakeClock()

    class StopAfter:
        def is_set(self) -> bool:
            return clock.t >= 101.0

    stats = run(sc, 1, StopAfter(), clock=clock, loop=LoopConfig(), transports=memory)
    # 1 s of fake time: 200 wakes of 5 ms (one more if float sums land just short of 101.0), 1 kHz steps.
    assert stats.wakes in (200, 201) and abs(stats.steps - 5 * stats.wakes) <= 5 and stats.resyncs == 0


def test_offboard_command_follows_each_new_setpoint_and_the_arming() -> None:
    """In OFFBOARD the inner loop holds the last setpoint's attitude and thrust; a new setpoint (even an equal
    one), leaving OFFBOARD or a disarm changes the command at the next wake, and nothing else does."""
    host = _host()
    v = host.vehicles[0]
    try:
        max_thrust = v.model.max_thrust_n
        v.fsm.on_setpoint(parse_attitude_target(7, (1.0, 0, 0, 0), 0.7, 0.0))
        v.fsm.request_arm(0.0, True)
        assert v.fsm.request_mode(0.0, Px4Mode.OFFBOARD) == 0
        host.tick(0.005)
        assert v.command.thrust_n == pytest.approx(0.7 * max_thrust)
        held = v.command
        host.tick(0.010)
        assert v.command is held  # the same setpoint: the same command, not recomputed
        tilt = parse_attitude_target(7, (np.cos(0.05), np.sin(0.05), 0, 0), 0.6, 0.012)
        v.fsm.on_setpoint(tilt)
        host.tick(0.015)
        assert v.command.thrust_n == pytest.approx(0.6 * max_thrust)
        np.testing.assert_allclose(v.command.eta_sp_rad, tilt.eta_enu_rad)
        v.fsm.on_setpoint(parse_attitude_target(7, (np.cos(0.05), np.sin(0.05), 0, 0), 0.6, 0.017))
        host.tick(0.020)
        assert v.command is not held and v.command.thrust_n == pytest.approx(0.6 * max_thrust)
        assert v.fsm.request_mode(0.02, Px4Mode.HOLD) == 0
        host.tick(0.025)
        assert v.command.thrust_n != pytest.approx(0.6 * max_thrust)  # HOLD: the vehicle's own controller
        assert v.fsm.request_mode(0.03, Px4Mode.OFFBOARD) == 0  # back, with the same setpoint as before
        host.tick(0.035)
        assert v.command.thrust_n == pytest.approx(0.6 * max_thrust)
        v.fsm.request_arm(0.04, False, force=True)
        host.tick(0.045)
        assert v.command.thrust_n == 0.0  # disarmed: idle, though the setpoint is the same
        turned = RigidBodyState(v.body.p, v.body.v, np.array([0.0, 0.0, 1.0]), v.body.omega)
        v.adopt(turned, v.on_ground)
        v.serve(0.050)
        assert v.command.thrust_n == 0.0 and v.command.eta_sp_rad[2] == 1.0  # level at the heading it has now
    finally:
        host.close()
