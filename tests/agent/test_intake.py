"""A host's MAVLink input read for all its agents at once (`HostIntake`) leaves every agent's view and link exactly
as the per-message path (`MavlinkLink.poll` then `VehicleView.handle`) leaves it: positions, velocities and
attitudes to the bit, stale and non-finite samples refused alike, foreign senders and bad frames counted alike,
a signing link read the whole way."""
from __future__ import annotations

import math
import random
from types import SimpleNamespace

import numpy as np
import pytest

from gcs.agent.intake import HostIntake
from gcs.agent.vehicle_view import VehicleView
from gcs.mavlink.codec import DropReason, MavCodec
from gcs.mavlink.link import MavlinkLink
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import mavlink2
from gcs.mavlink.signing import new_signing

N = 6
KEY = bytes(range(32))


class Clock:
    def __init__(self) -> None:
        self.t = 50.0

    def now(self) -> float:
        return self.t


def _agent(i: int, clock: Clock, signing: bool = False) -> SimpleNamespace:
    codec = MavCodec(255, 190, signing=new_signing(KEY, 1, 1.7e9) if signing else None)
    link = MavlinkLink(MemoryTransport(), codec, target_system=i, clock=clock.now)
    view = VehicleView(origin_enu_m=np.array([3.0 * i, -1.5 * i, 0.25 * i]))
    return SimpleNamespace(link=link, view=view, clock=clock)


def _datagrams(own: MavCodec, tick: int, rng: random.Random) -> list[bytes]:
    """What a vehicle sends in one period: two positions (one of them older), an attitude, a heartbeat, sometimes a
    non-finite sample, a frame from another system and a corrupt one."""
    i = own.system_id
    other = MavCodec(i + 100, 1)
    t = 1000 * (tick + 1) + rng.randrange(0, 500)
    pos = [rng.uniform(-50, 50) for _ in range(6)]
    q = [rng.uniform(-1, 1) for _ in range(4)]
    out = [own.encode(own.mav.local_position_ned_encode(t, *pos)),
           own.encode(own.mav.local_position_ned_encode(t - 5, *pos[::-1])),  # older: refused as stale
           own.encode(own.mav.attitude_quaternion_encode(t, *q, 0.1, 0.2, 0.3, (1, 0, 0, 0))),
           own.encode(own.mav.heartbeat_encode(2, 12, 129, 393216, 4, 3)),
           other.encode(other.mav.local_position_ned_encode(t + 9, *pos))]  # another system: counted, ignored
    if i % 3 == 0:
        out.append(own.encode(own.mav.local_position_ned_encode(t + 7, math.nan, *pos[1:])))  # non-finite
        out.append(own.encode(own.mav.attitude_quaternion_encode(t + 7, math.inf, 0, 0, 0, 0, 0, 0, (1, 0, 0, 0))))
    bad = bytearray(own.encode(own.mav.local_position_ned_encode(t + 8, *pos)))
    bad[-1] ^= 0xFF  # a corrupt CRC: dropped and counted as BAD_CRC
    out.append(bytes(bad))
    return out


def _view_state(v: VehicleView) -> tuple:
    """What the agent reads of its view (arrays as the exact float64 bits: NaN equal to NaN)."""
    bits = lambda a: None if a is None else np.asarray(a, dtype=float).tobytes()  # noqa: E731
    return (bits(v.p), bits(v.v), bits(v.eta),
            v.state_boot_ms, v.state_count, v.stale_samples, v.state_at, v.frame_at, v.mode, v.armed)


@pytest.mark.parametrize("signing", [False, True], ids=["plain", "signed"])
def test_the_batched_intake_reads_what_each_agent_reads_alone(signing: bool) -> None:
    clock = Clock()
    batched = [_agent(i, clock, signing) for i in range(1, N + 1)]
    alone = [_agent(i, clock, signing) for i in range(1, N + 1)]
    intake, rng = HostIntake(), random.Random(3)
    vehicles = [MavCodec(i, 1, signing=new_signing(KEY, 0, 1.7e9) if signing else None) for i in range(1, N + 1)]
    for tick in range(5):
        clock.t += 0.01
        for i in range(N):
            for d in _datagrams(vehicles[i], tick, rng):
                batched[i].link.transport.deliver(d)
                alone[i].link.transport.deliver(d)
        intake.drain(batched)
        for a in alone:
            for msg in a.link.poll():
                a.view.handle(msg, a.clock.now())
        for a, b in zip(batched, alone):
            assert _view_state(a.view) == _view_state(b.view), tick
            assert a.link.counters.as_dict() == b.link.counters.as_dict()
            assert a.link.counters.foreign_systems == b.link.counters.foreign_systems
    for a in batched:
        # the first period's samples came before the heartbeat that locks the vehicle's address: ignored
        assert a.view.state_count == 4 and a.view.stale_samples == 4 and np.isfinite(a.view.eta).all()
        if signing:  # the other system's frames are unsigned, the corrupt one's signature is cut: refused as forged
            assert a.link.counters.bad_signature == 10
        else:
            assert a.link.counters.dropped_by[DropReason.BAD_CRC] == 5 and a.link.counters.foreign == 5


def test_plain_frames_are_put_apart_only_where_the_link_reads_no_signatures() -> None:
    clock = Clock()
    plain, signed = _agent(1, clock), _agent(1, clock, signing=True)
    own = MavCodec(1, 1)
    heartbeat = own.encode(own.mav.heartbeat_encode(2, 12, 129, 393216, 4, 3))  # locks the vehicle's address
    frame = own.encode(own.mav.local_position_ned_encode(10, 1, 2, 3, 4, 5, 6))
    extras = {mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: mavlink2.MAVLink_local_position_ned_message.crc_extra}
    plain.link.transport.deliver(heartbeat)
    plain.link.transport.deliver(frame)
    msgs, frames = plain.link.drain(extras)
    assert [m.get_type() for m in msgs] == ["HEARTBEAT"]
    assert frames == {mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED: [frame]}
    signed.link.transport.deliver(frame)  # unsigned, where signing is required: refused, never put apart
    msgs, frames = signed.link.drain(extras)
    assert msgs == [] and frames == {} and signed.link.counters.bad_signature == 1
