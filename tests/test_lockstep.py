"""The lockstep clock's protocol (gcs/lockstep.py): the coordinator's rule, the wire format, and a member's clock
running its own wakes ahead within a grant's horizon; on an in-memory session (the real Zenoh rounds fly in
tests/integration/test_scale.py, bit for bit against gcs sim)."""
from __future__ import annotations

import threading

import pytest

from gcs.lockstep import NEVER_US, Grant, LockstepClock, Wait, next_grant


def test_the_earliest_wake_is_granted_only_once_every_member_waits():
    assert next_grant({"a": 5, "b": None}) is None  # b still runs its step
    assert next_grant({"a": NEVER_US, "b": NEVER_US}) is None  # everyone has left
    assert next_grant({"vehicles": 5000, "agents": 11000, "leader": 10600}) == (5000, 10600, ("vehicles",))


def test_the_horizon_is_the_earliest_other_wake_for_a_member_released_alone_and_none_for_several():
    t, h, released = next_grant({"vehicles": 15000, "agents": 21000, "leader": 20600, "launcher": 50300})
    assert (t, h, released) == (15000, 20600, ("vehicles",))  # it may run its 20 ms wake (< 20.6 ms) unasked
    t, h, released = next_grant({"v1": 3000, "v2": 3000, "agents": 4000})
    assert (t, h, set(released)) == (3000, 3000, {"v1", "v2"})  # two run at once: neither runs ahead
    assert next_grant({"only": 7000, "gone": NEVER_US}) == (7000, NEVER_US, ("only",))


def test_the_wire_format_round_trips_and_refuses_a_horizon_before_its_time():
    g = Grant(7, 5000, 10600)
    assert Grant.decode(g.encode()) == g and Wait.decode(Wait(3, 42).encode()) == Wait(3, 42)
    with pytest.raises(ValueError, match="horizon"):
        Grant.decode(Grant(7, 5000, 4000).encode())
    with pytest.raises(ValueError, match="expected"):
        Grant.decode(g.encode()[:-1])


class _Sample:
    def __init__(self, payload: bytes) -> None:
        self.payload = self
        self._b = payload

    def to_bytes(self) -> bytes:
        return self._b


class _Publisher:
    def __init__(self, on_put) -> None:
        self.on_put = on_put

    def put(self, payload: bytes) -> None:
        self.on_put(Wait.decode(payload))

    def undeclare(self) -> None:
        pass


class _Session:
    """Just what LockstepClock declares; a wait is answered at once by `answer(wait) -> Grant`."""

    def __init__(self, answer) -> None:
        self.answer, self.waits, self._cb = answer, [], None

    def declare_publisher(self, key, **_):
        return _Publisher(self._on_wait)

    def declare_subscriber(self, key, handler):
        self._cb = handler
        return _Publisher(None)

    def _on_wait(self, w: Wait) -> None:
        self.waits.append(w.t_us)
        g = self.answer(w)
        if g is not None:  # as the coordinator would (the grant may arrive before the member waits on it)
            self._cb(_Sample(g.encode()))


@pytest.fixture
def member(monkeypatch):
    # the handler object Zenoh would take: keep the plain callable
    import gcs.lockstep as lockstep
    monkeypatch.setattr(lockstep.zenoh.handlers, "Callback", lambda fn, indirect=False: fn)

    def make(answer):
        session = _Session(answer)
        return LockstepClock(session, "s", "vehicles", epoch_s=100.0), session
    return make


def test_a_member_released_alone_runs_its_wakes_before_the_horizon_without_a_round(member):
    horizons = {5000: 10_600, 15000: 20_000}  # the second: another member wakes at 20 ms too
    clock, session = member(lambda w: Grant(w.seq, w.t_us, horizons.get(w.t_us, w.t_us)))
    clock.sleep_until(0.005)  # granted at 5 ms, horizon 10.6 ms
    assert clock.now() == pytest.approx(0.005) and session.waits == [5000]
    clock.sleep_until(0.010)  # before the horizon: no wait published, now() moves on
    assert clock.now() == pytest.approx(0.010) and session.waits == [5000] and clock.rounds == 1
    assert clock.wall() == pytest.approx(100.010)
    clock.sleep_until(0.015)  # past it: a round again
    assert session.waits == [5000, 15000] and clock.now() == pytest.approx(0.015)
    clock.sleep_until(0.020)  # at the horizon, not before it: a round (the other member goes first or with it)
    assert session.waits == [5000, 15000, 20000] and clock.rounds == 3


def test_a_grant_for_an_earlier_time_does_not_release_a_member(member):
    clock, session = member(lambda w: None)  # the coordinator answers later, by hand
    released = threading.Event()

    def wait():
        clock.sleep_until(0.011)
        released.set()
    t = threading.Thread(target=wait)
    t.start()
    while not session.waits:
        pass
    session._cb(_Sample(Grant(1, 5000, 10600).encode()))  # another member's grant
    assert not released.wait(0.3)
    session._cb(_Sample(Grant(2, 11000, 15000).encode()))
    assert released.wait(2.0)
    t.join()
    assert clock.now() == pytest.approx(0.011)
