"""The lockstep clock's protocol (gcs/lockstep.py): the coordinator's rule, the wire format, and a member's clock
running its own wakes ahead within a grant's horizon; on an in-memory session (the real Zenoh rounds fly in
tests/integration/test_scale.py, bit for bit against gcs sim)."""
from __future__ import annotations

import threading

import pytest

from gcs.lockstep import NEVER_US, Grant, LockstepClock, Release, Wait, next_releases, role_of, talk


def _partners(*members: str) -> dict[str, tuple[str, ...]]:
    return {m: tuple(p for p in members if p != m and talk(m, p)) for m in members}


ALL = _partners("vehicles-1-4", "agents-1-4", "leader", "launcher")


def test_who_talks_with_whom_by_role():
    assert role_of("vehicles-1-16") == role_of("vehicle-3") == "vehicle" and role_of("agents-1,3-4") == "agent"
    assert not talk("vehicle-1", "vehicle-2") and not talk("vehicles-1-16", "leader")
    assert talk("vehicle-1", "agent-1") and talk("agents-1-8", "agents-9-16") and talk("leader", "agent-2")
    assert all(talk("launcher", m) for m in ("vehicle-1", "agent-1", "leader"))


def test_nothing_is_released_while_a_member_runs_or_once_all_have_left():
    assert next_releases({"agent-1": 5, "launcher": None}, _partners("agent-1", "launcher")) == ()
    assert next_releases({"agent-1": NEVER_US, "launcher": NEVER_US}, _partners("agent-1", "launcher")) == ()


def test_the_earliest_member_runs_ahead_to_its_partners_earliest_wake():
    waits = {"vehicles-1-4": 5000, "agents-1-4": 11000, "leader": 10600, "launcher": 50300}
    # the leader does not talk to the vehicles: their horizon is the agents' 11 ms, not the leader's 10.6, and the
    # leader runs its 10.6 ms step meanwhile (only the agents and the launcher wait for it)
    assert set(next_releases(waits, ALL)) == {Release("vehicles-1-4", 5000, 11000), Release("leader", 10600, 11000)}
    assert next_releases({**waits, "leader": 12000}, ALL) == (Release("vehicles-1-4", 5000, 11000),)


def test_members_that_do_not_talk_run_side_by_side_at_their_own_times():
    waits = {"vehicles-1-4": 15000, "agents-1-4": 21000, "leader": 20600, "launcher": 50300}
    assert set(next_releases(waits, ALL)) == {Release("vehicles-1-4", 15000, 21000), Release("leader", 20600, 21000)}
    # the agents talk with both: they wait for both
    assert next_releases({**waits, "agents-1-4": 16000}, ALL) == (Release("vehicles-1-4", 15000, 16000),)


def test_partners_waking_together_run_together_without_running_ahead():
    members = _partners("agents-1-8", "agents-9-16", "vehicles-1-16", "launcher")
    waits = {"agents-1-8": 1000, "agents-9-16": 1000, "vehicles-1-16": 5000, "launcher": 300_000}
    assert set(next_releases(waits, members)) == {Release("agents-1-8", 1000, 1000), Release("agents-9-16", 1000, 1000)}
    # partners all gone: it runs ahead a bounded step per round, not unbounded
    assert next_releases({"only": 7000, "gone": NEVER_US}, _partners("only", "gone")) == (Release("only", 7000, 107_000),)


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
        self.answer, self.waits, self.handlers = answer, [], {}

    def declare_publisher(self, key, **_):
        return _Publisher(self._on_wait)

    def declare_subscriber(self, key, handler):
        self.handlers[key.rsplit("/", 1)[-1] if "/grant/" in key else "end"] = handler
        return _Publisher(None)

    def _cb(self, sample) -> None:  # a grant on the member's own key
        self.handlers["vehicles"](sample)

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


def _waiting(clock: LockstepClock, t_s: float) -> tuple[threading.Thread, threading.Event]:
    """A thread in `clock.sleep_until(t_s)`, and the event it sets once released."""
    released = threading.Event()

    def wait() -> None:
        clock.sleep_until(t_s)
        released.set()
    thread = threading.Thread(target=wait)
    thread.start()
    return thread, released


def test_a_grant_for_an_earlier_time_does_not_release_a_member(member):
    clock, session = member(lambda w: None)  # the coordinator answers later, by hand
    t, released = _waiting(clock, 0.011)
    while not session.waits:
        pass
    session._cb(_Sample(Grant(1, 5000, 10600).encode()))  # another member's grant
    assert not released.wait(0.3)
    session._cb(_Sample(Grant(2, 11000, 15000).encode()))
    assert released.wait(2.0)
    t.join()
    assert clock.now() == pytest.approx(0.011)


def test_a_stopping_member_stops_waiting_once_the_clock_has_ended(member):
    stopping = threading.Event()
    clock, session = member(lambda w: None)
    clock.stopping = stopping.is_set
    t, done = _waiting(clock, 0.005)
    stopping.set()
    assert not done.wait(0.5)  # stopping, but the clock goes on: it waits for its grant
    session.handlers["end"](_Sample(b"LSE1"))
    assert done.wait(2.0)
    t.join()


class _Proc:
    def __init__(self) -> None:
        self.code = None

    def poll(self):
        return self.code


def test_a_member_whose_process_died_is_left_for_the_clock(tmp_path):
    from gcs.launch_lockstep import DepartureWatch
    from gcs.supervisor import Supervisor

    sup = Supervisor(tmp_path)
    sup.procs = {"agents-1-4": (None, _Proc()), "vehicles-1-4": (None, _Proc())}  # started: their processes stand in

    class Coordinator:
        left: list = []

        def leave(self, name):
            self.left.append(name)
    coordinator = Coordinator()
    watch = DepartureWatch(sup, coordinator, ["agents-1-4", "vehicles-1-4", "leader"])  # the leader not started yet
    try:
        watch.poll()
        assert coordinator.left == []
        sup.procs["agents-1-4"][1].code = -9  # SIGKILL
        watch.poll()
        watch.poll()
        assert coordinator.left == ["agents-1-4"]  # once
    finally:
        watch.close()
