"""The vehicle's MAVLink server in-process: memory transports and a fake clock, byte for byte, no socket."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import ATTITUDE_THRUST_TYPE_MASK, Px4Mode, mavlink2
from gcs.scenario import load_scenario
from simvehicle.host import VehicleHost

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
WAKE_S = 0.005
OFFBOARD_P1 = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
GROUND = ("127.0.0.1", 14540)


class Bench:
    """One vehicle and a ground station talking to it through memory transports."""

    def __init__(self, *overrides: str) -> None:
        sc = load_scenario(CONFIG, ["mavlink.gcs_link=false", *overrides])
        self.transports: list[MemoryTransport] = []
        self.t = 0.0
        self.host = VehicleHost(sc, (1,), now=self.t, transports=self._transport, wall=1.7e9)
        self.vehicle = self.host.vehicles[0]
        self.link = self.transports[0]
        self.gcs = MavCodec(245, 190)
        self.heard: list[tuple[float, object]] = []

    def _transport(self, _endpoints) -> MemoryTransport:
        self.transports.append(MemoryTransport())
        return self.transports[-1]

    def send(self, msg, source=GROUND) -> None:
        self.link.deliver(self.gcs.encode(msg), source)

    def run(self, seconds: float) -> None:
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t += WAKE_S
            self.host.tick(self.t)
            for frame in self.link.take_sent():
                self.heard += [(self.t, m) for m in self.gcs.decode(frame).messages]

    def last(self, kind: str, since: float = -1.0):
        found = [m for t, m in self.heard if m.get_type() == kind and t >= since]
        assert found, f"no {kind} since {since}"
        return found[-1]

    def command(self, cmd: int, *params: float):
        p = list(params) + [0.0] * (7 - len(params))
        t0 = self.t
        self.send(self.gcs.mav.command_long_encode(1, 1, cmd, 0, *p))
        self.run(2 * WAKE_S)
        return next(m for t, m in self.heard if t > t0 and m.get_type() == "COMMAND_ACK" and m.command == cmd)

    def setpoint(self, thrust: float = 0.0, q=(1.0, 0.0, 0.0, 0.0)) -> None:
        self.send(self.gcs.mav.set_attitude_target_encode(0, 1, 1, ATTITUDE_THRUST_TYPE_MASK, list(q), 0.0, 0.0, 0.0,
                                                          thrust))

    def stream(self, seconds: float, thrust: float = 0.0, period: float = 0.02) -> None:
        end = self.t + seconds
        while self.t < end:
            self.setpoint(thrust)
            self.run(period)


@pytest.fixture
def bench() -> Bench:
    b = Bench()
    b.run(1.1)
    return b


def test_heartbeat_and_telemetry_from_boot(bench: Bench) -> None:
    hb = bench.last("HEARTBEAT")
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, mavlink2.MAV_COMP_ID_AUTOPILOT1)
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4,
                                                        Px4Mode.HOLD.custom_mode)
    assert hb.system_status == mavlink2.MAV_STATE_STANDBY
    lp = bench.last("LOCAL_POSITION_NED")
    assert (lp.x, lp.y, lp.z) == (0.0, 0.0, 0.0)  # origin at the spawn point
    rate = sum(1 for t, m in bench.heard if m.get_type() == "LOCAL_POSITION_NED" and t > 0.1) / 1.0
    assert rate == pytest.approx(30.0, rel=0.05)  # PX4 onboard default (mavlink_main.cpp)


def test_arm_is_acknowledged_to_the_sender(bench: Bench) -> None:
    ack = bench.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and (ack.target_system, ack.target_component) == (245, 190)
    bench.run(1.0)
    assert bench.last("HEARTBEAT").base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
    assert bench.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 3).result == mavlink2.MAV_RESULT_DENIED


def test_offboard_needs_a_fresh_setpoint_stream_and_falls_back_after_com_of_loss_t(bench: Bench) -> None:
    assert bench.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink2.MAV_RESULT_ACCEPTED
    main, sub = Px4Mode.OFFBOARD.value
    assert bench.command(mavlink2.MAV_CMD_DO_SET_MODE, OFFBOARD_P1, main, sub).result == \
        mavlink2.MAV_RESULT_TEMPORARILY_REJECTED
    bench.stream(0.5, thrust=0.3)
    assert bench.command(mavlink2.MAV_CMD_DO_SET_MODE, OFFBOARD_P1, main, sub).result == mavlink2.MAV_RESULT_ACCEPTED
    bench.stream(0.5, thrust=0.3)
    last_setpoint = bench.vehicle.fsm.setpoint.time_s  # when the vehicle took the last one
    bench.run(1.5)
    text = next((t, m) for t, m in bench.heard if m.get_type() == "STATUSTEXT" and "Offboard loss" in m.text)
    assert text[0] - last_setpoint == pytest.approx(1.0, abs=2 * WAKE_S)  # COM_OF_LOSS_T = 1.0 s, to the wake
    bench.run(1.0)
    hb = bench.last("HEARTBEAT", since=text[0])
    assert hb.custom_mode == Px4Mode.HOLD.custom_mode and hb.system_status == mavlink2.MAV_STATE_CRITICAL


def test_malformed_input_is_counted_never_applied_and_the_reply_goes_to_valid_senders(bench: Bench) -> None:
    good = bench.gcs.encode(bench.gcs.mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID,
                                                           0, 0, 0))
    junk = [b"", b"\x00" * 300, good[:5], good[:-1] + bytes([good[-1] ^ 0xFF]), bytes(range(256)) * 4]
    for data in junk * 10:
        bench.link.deliver(data, ("10.9.9.9", 9999))
    bench.setpoint(thrust=1.5)  # out of range: refused
    bench.setpoint(q=(0.5, 0.5, 0.0, 0.0))  # not a unit quaternion: refused
    bench.run(0.5)
    assert bench.link.peer != ("10.9.9.9", 9999)  # garbage never moves where the vehicle replies
    status = bench.last("SYS_STATUS", since=bench.t - 0.21)
    assert status.errors_comm >= len(junk) * 10 - 10 + 2
    assert bench.vehicle.fsm.setpoint is None and not bench.vehicle.fsm.armed
