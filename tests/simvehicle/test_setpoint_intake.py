"""A host's SET_ATTITUDE_TARGET frames of one wake, read together (`AttitudeTargetBatch`): the same setpoints to the
bit, the same rejections and reasons, the same counts as the message-by-message handlers give; and a wake that
holds anything else is left to them, in the order it arrived."""
from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.mavlink.codec import MavCodec, SequenceLoss
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import THRUST_BODY_SET, mavlink2
from gcs.mavlink.signing import ReplayGuard, Signing
from gcs.scenario import load_scenario
from simvehicle.host import VehicleHost
from simvehicle.setpoint_intake import AttitudeTargetBatch, SetpointIntake
from simvehicle.setpoints import AttitudeSetpoint, RateSetpoint, parse_attitude_target

M = mavlink2
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
SC = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
RATES_ONLY = M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE  # attitude ignored, roll and pitch rates given


def _targets(rng: np.random.Generator) -> list[dict]:
    """Setpoints an agent sends, and everything the vehicle must refuse or ignore."""
    out = []
    for _ in range(40):  # valid attitudes, unit to within float32 and to within the 1e-3 tolerance
        q = rng.normal(size=4)
        q = q / np.linalg.norm(q) * (1.0 + rng.uniform(-9e-4, 9e-4))
        out.append(dict(q=q.tolist(), thrust=float(rng.uniform(0, 1)), type_mask=7))
    out += [dict(q=[1.0, 0.0, 0.0, 0.0], thrust=0.0, type_mask=0), dict(q=[0.0, 0.0, 0.0, 1.0], thrust=1.0,
                                                                        type_mask=7)]
    bad_q = [[math.nan, 0, 0, 0], [1.01, 0, 0, 0], [0.0, 0, 0, 0], [math.inf, 0, 0, 0]]
    out += [dict(q=q, thrust=0.5, type_mask=7) for q in bad_q]
    out += [dict(thrust=t) for t in (-0.01, 1.01, math.nan)]
    out += [dict(type_mask=m) for m in (M.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, THRUST_BODY_SET,
                                         M.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE | 3)]
    out += [dict(type_mask=RATES_ONLY, rates=(0.1, -0.2, 0.3)), dict(type_mask=RATES_ONLY, rates=(math.nan, 0, 0)),
            dict(type_mask=RATES_ONLY | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE, rates=(0.1, 0.2, 9.0))]
    out += [dict(target_system=7), dict(target_system=0), dict(target_component=5), dict(target_component=0)]
    return out


def _frames(targets: list[dict], system_id: int) -> list[bytes]:
    codec = MavCodec(250, 190)
    frames = []
    for t in targets:
        q, rates = t.get("q", [1.0, 0.0, 0.0, 0.0]), t.get("rates", (0.0, 0.0, 0.0))
        frames.append(codec.encode(codec.mav.set_attitude_target_encode(
            time_boot_ms=1000, target_system=t.get("target_system", system_id),
            target_component=t.get("target_component", 1), type_mask=t.get("type_mask", 7), q=q,
            body_roll_rate=rates[0], body_pitch_rate=rates[1], body_yaw_rate=rates[2], thrust=t.get("thrust", 0.5))))
    return frames


class _Link:
    """A vehicle's link as the batch reads it, with a state machine that records what it is handed."""

    def __init__(self, system_id: int = 1, signed: bool = False, datagram: bool = True) -> None:
        self.taken: list = []
        self.rejected: list[tuple[str, str]] = []
        self.ignored: Counter[str] = Counter()
        fsm = SimpleNamespace(behaviour=SimpleNamespace(accept_setpoints=True), on_setpoint=self.taken.append)
        self.codec = MavCodec(system_id, 1)
        if signed:
            self.codec.set_signing(Signing(bytes(range(32)), 0, ReplayGuard()))
        self.transport = MemoryTransport(datagram=datagram)
        self.uplink = SequenceLoss()
        self.setpoints = SetpointIntake(endpoints=SC.endpoints(system_id), vehicle=SimpleNamespace(fsm=fsm),
                                        ignored=self.ignored, reject=lambda c, r: self.rejected.append((c, r)))

    def one_by_one(self, now: float, reads: list[tuple[bytes, object]]) -> None:
        """The message-by-message path: what `MavlinkServer.process` does with each datagram."""
        for data, source in reads:
            msgs = self.codec.decode(data).messages
            if msgs:
                self.transport.reply_to(source)
            for msg in msgs:
                self.uplink.see(msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq())
                self.setpoints.on_attitude_target(now, msg)


def _same(a, b) -> None:
    assert type(a) is type(b)
    if isinstance(a, AttitudeSetpoint):
        assert a.q_ned_frd.tobytes() == b.q_ned_frd.tobytes() and a.eta_enu_rad.tobytes() == b.eta_enu_rad.tobytes()
        assert (a.thrust, a.type_mask, a.time_s) == (b.thrust, b.type_mask, b.time_s)
        assert type(a.thrust) is float and type(a.type_mask) is int
    else:
        assert isinstance(a, RateSetpoint)
        assert a.rates_flu_rps.tobytes() == b.rates_flu_rps.tobytes() and (a.thrust, a.time_s) == (b.thrust, b.time_s)


@pytest.mark.parametrize("seed", [1, 2])
def test_the_batch_takes_what_the_messages_give_to_the_bit(seed):
    frames = _frames(_targets(np.random.default_rng(seed)), system_id=1)
    del frames[5:8]  # a gap in the sender's sequence numbers: three frames lost on the way
    reads = [(f, ("127.0.0.1", 9000 + k)) for k, f in enumerate(frames)]
    alone, batched = _Link(), _Link()
    alone.one_by_one(2.5, reads)
    batch = AttitudeTargetBatch()
    assert batch.takes(2.5, [(batched, reads)])
    batch.apply()
    assert len(batched.taken) == len(alone.taken) > 40 and len(alone.rejected) >= 10
    for a, b in zip(alone.taken, batched.taken):
        _same(a, b)
    assert batched.rejected == alone.rejected  # the same reasons, in the same order
    assert batched.ignored == alone.ignored and sum(alone.ignored.values()) == 2  # system 7, component 5
    assert vars(batched.uplink) == vars(alone.uplink) and alone.uplink.expected == alone.uplink.received + 3
    assert batched.transport.peer == alone.transport.peer == reads[-1][1]  # whoever sent the last valid frame
    batch.apply()
    assert len(batched.taken) == len(alone.taken)  # applied once


def test_two_links_of_one_vehicle_are_taken_in_the_order_they_were_read():
    first, second = _frames([dict(thrust=0.25)], system_id=1), _frames([dict(thrust=0.75)], system_id=1)
    onboard, gcs_link = _Link(), _Link()
    gcs_link.setpoints, gcs_link.taken = onboard.setpoints, onboard.taken  # one vehicle: one state machine
    batch = AttitudeTargetBatch()
    assert batch.takes(1.0, [(onboard, [(first[0], None)]), (gcs_link, [(second[0], None)])])
    batch.apply()
    assert [sp.thrust for sp in onboard.taken] == [0.25, 0.75]
    assert onboard.uplink.received == gcs_link.uplink.received == 1


def test_the_checks_are_the_per_message_functions():
    """A setpoint the batch accepts is `parse_attitude_target`'s; the frames the vehicle hosts see every wake."""
    [frame] = _frames([dict(q=[0.9990482, 0.0436194, 0.0, 0.0], thrust=0.62, type_mask=7)], system_id=2)
    link = _Link(system_id=2)
    batch = AttitudeTargetBatch()
    assert batch.takes(1.0, [(link, [(frame, None)])])
    batch.apply()
    [sp] = link.taken
    _same(sp, parse_attitude_target(7, [np.float32(x).item() for x in (0.9990482, 0.0436194, 0.0, 0.0)],
                                    np.float32(0.62).item(), 1.0))


def test_a_wake_with_anything_else_is_read_message_by_message():
    frames = _frames([dict(q=[1.0, 0.0, 0.0, 0.0])], system_id=1)
    heartbeat = MavCodec(250, 190)
    hb = heartbeat.encode(heartbeat.mav.heartbeat_encode(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0))
    batch = AttitudeTargetBatch()
    link, other = _Link(), _Link()
    assert not batch.takes(0.0, [(link, [(frames[0], None), (hb, None)])])  # a heartbeat beside it
    assert not batch.takes(0.0, [(link, [(frames[0], None)]), (other, [(hb, None)])])  # on another of its links
    assert not batch.takes(0.0, [(_Link(signed=True), [(frames[0], None)])])  # a link that verifies signatures
    assert not batch.takes(0.0, [(_Link(datagram=False), [(frames[0], None)])])  # a byte stream
    assert not batch.takes(0.0, [(link, [(frames[0][:-1], None)])])  # a cut frame
    assert not batch.takes(0.0, [(link, [])])  # nothing to read
    batch.apply()
    assert link.taken == [] and link.uplink.received == 0


def test_a_host_reads_its_vehicles_setpoints_together_and_applies_them_as_alone():
    sc = load_scenario(CONFIG, ["mavlink.gcs_link=false"])
    host = VehicleHost(sc, (1, 2), now=0.0, transports=lambda _ep: MemoryTransport())
    alone = VehicleHost(sc, (1,), now=0.0, transports=lambda _ep: MemoryTransport())
    try:
        assert host.setpoints is not None and alone.setpoints is None
        [frame] = _frames([dict(q=[0.9990482, 0.0436194, 0.0, 0.0], thrust=0.62)], system_id=1)
        for v in (*host.vehicles, alone.vehicles[0]):
            v.server.transport.deliver(frame if v.agent.id == 1 else _frames([dict()], system_id=2)[0])
        host.tick(0.005)
        alone.tick(0.005)
        _same(host.vehicles[0].fsm.setpoint, alone.vehicles[0].fsm.setpoint)
        assert host.vehicles[1].fsm.setpoint.thrust == pytest.approx(0.5)
        assert [v.server.uplink.received for v in host.vehicles] == [1, 1] and alone.vehicles[0].server.uplink.received == 1
    finally:
        host.close()
        alone.close()
