"""Lockstep: the whole SITL swarm on one simulated clock (`gcs up --lockstep`), as PX4 runs in lockstep with
its simulator. Simulated time advances only when every process has finished its step, so a run's results
do not depend on the machine's load; it runs as fast as the steps allow (faster than real time for a small swarm).

The protocol is conservative discrete-event scheduling over Zenoh (through the launcher's `gcs router`,
so that what a process publishes during its step reaches its readers before the grant that follows):

- every member (vehicle host, agent process, leader, launcher) blocks in `LockstepClock.sleep_until(t)`
  after saying on `clock/wait/<member>` when it wants to wake next;
- once every member is waiting, the coordinator releases (on `clock/grant/<member>`) every member whose wake is
  the earliest among the members it talks with, each at its own time T (now() = T); the others keep waiting.
  The earliest wake of all is always released; members whose roles never talk (two vehicle hosts; a vehicle host
  and the leader) do not wait for each other, so a vehicle host and the leader may run side by side;
- a grant also carries a horizon H: the earliest wake of the members the released one talks with (H = T when
  one of them wakes at T too). Nothing can reach it before H (they are all waiting), so it runs its own later
  wakes before H without asking (a vehicle host's half-period physics wake): fewer rounds, the same order of
  events, the same records;
- a member that leaves (its process ends) asks for infinity; one that dies is removed by the launcher
  (`gcs/launch_lockstep.py`'s DepartureWatch); when the run ends the coordinator says so on `clock/end`.

Times are whole microseconds on the wire, so that float sums of periods (0.1 + 0.2) meet on one instant.
"""
from __future__ import annotations

import json
import logging
import math
import struct
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import zenoh

from gcs.scenario.ids import id_text

log = logging.getLogger(__name__)

NEVER_US = (1 << 62)  # a member that has left: it never needs to wake
_WAIT = struct.Struct("<4sIq")  # magic, sequence, wake time (us)
_GRANT = struct.Struct("<4sIqq")  # magic, grant number, granted time (us), horizon (us)
WAIT_MAGIC, GRANT_MAGIC = b"LSW1", b"LSG2"
STOP_POLL_S = 0.2  # how often a waiting member looks at its stop flag
JOIN_S = 1e-6  # the first instant: every member has joined
# Members that talk never step at the same instant (which of two would go first is a race): vehicle hosts on
# the join's grid, the launcher 0.3 ms and the leader 0.6 ms past it, agents 1 ms past their period's start.
LAUNCHER_PHASE_S = 0.0003
LEADER_PHASE_S = 0.0006
QUIET_S = 2.5  # a stopping member waits no longer once no grant has come for this long (its router or launcher gone
# before the end was said); below the launcher's 3 s grace before it kills a child
MAX_AHEAD_US = 100_000  # a member runs ahead at most this far in one round (its partners all gone: no bound else)
END_PAYLOAD = b"LSE1"  # the coordinator's last word on clock/end: no grant will come any more


def grant_key(swarm_id: str, member: str) -> str:
    return f"swarm/{swarm_id}/clock/grant/{member}"


def end_key(swarm_id: str) -> str:
    return f"swarm/{swarm_id}/clock/end"


def wait_key(swarm_id: str, member: str) -> str:
    return f"swarm/{swarm_id}/clock/wait/{member}"


def member_name(role: str, ids: tuple[int, ...] = ()) -> str:
    """A process's name in the lockstep (and the launcher's child name): vehicle-3, vehicles-1-16, agents-1,3-4,
    agent-2, leader."""
    if not ids:
        return role
    return f"{role}-{ids[0]}" if len(ids) == 1 else f"{role}s-{id_text(ids)}"  # 1-16, or 1,3-4: what --ids takes


def clock_session_config(connect: tuple[str, ...]) -> zenoh.Config:
    """A client session to the lockstep's router, for a process that has no other Zenoh traffic (a vehicle host)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return cfg


def to_us(t: float) -> int:
    return NEVER_US if math.isinf(t) else int(round(t * 1e6))


@dataclass(frozen=True)
class Wait:
    seq: int
    t_us: int

    def encode(self) -> bytes:
        return _WAIT.pack(WAIT_MAGIC, self.seq & 0xFFFFFFFF, self.t_us)

    @classmethod
    def decode(cls, payload: bytes) -> "Wait":
        if len(payload) != _WAIT.size:
            raise ValueError(f"lockstep wait: expected {_WAIT.size} bytes, got {len(payload)}")
        magic, seq, t_us = _WAIT.unpack(payload)
        if magic != WAIT_MAGIC or not 0 <= t_us <= NEVER_US:
            raise ValueError("lockstep wait: bad magic or time")
        return cls(seq, t_us)


@dataclass(frozen=True)
class Grant:
    k: int
    t_us: int
    horizon_us: int  # the released member may also run its own wakes before this, without a round

    def encode(self) -> bytes:
        return _GRANT.pack(GRANT_MAGIC, self.k & 0xFFFFFFFF, self.t_us, self.horizon_us)

    @classmethod
    def decode(cls, payload: bytes) -> "Grant":
        if len(payload) != _GRANT.size:
            raise ValueError(f"lockstep grant: expected {_GRANT.size} bytes, got {len(payload)}")
        magic, k, t_us, horizon_us = _GRANT.unpack(payload)
        if magic != GRANT_MAGIC or not 0 <= t_us < NEVER_US or not t_us <= horizon_us <= NEVER_US:
            raise ValueError("lockstep grant: bad magic, time or horizon")
        return cls(k, t_us, horizon_us)


# Pairs of roles whose processes exchange nothing (no MAVLink, no Zenoh sample either reads): they need not wait
# for each other. Every other pair talks, the launcher with everyone.
SILENT_ROLES = frozenset({frozenset({"vehicle"}), frozenset({"vehicle", "leader"})})


def role_of(member: str) -> str:
    """vehicle-3 and vehicles-1-16 -> vehicle; agents-1,3-4 -> agent; leader; launcher."""
    head = member.split("-", 1)[0]
    return head[:-1] if head in ("vehicles", "agents") else head


def talk(a: str, b: str) -> bool:
    return frozenset({role_of(a), role_of(b)}) not in SILENT_ROLES


@dataclass(frozen=True)
class Release:
    member: str
    t_us: int
    horizon_us: int


def next_releases(waiting: dict[str, int | None], partners: dict[str, tuple[str, ...]]) -> tuple[Release, ...]:
    """The coordinator's rule, given each member's requested wake (None: still running its step) and whom each talks
    with: nothing while any member runs; else every member (not gone) whose wake is the earliest among its partners',
    with its horizon (the earliest of those wakes, at most MAX_AHEAD_US on, or its own time when a partner wakes with
    it). The member with the earliest wake of all is always among them."""
    if any(v is None for v in waiting.values()):
        return ()
    out = []
    for m, t in waiting.items():
        if t is None or t >= NEVER_US:
            continue
        theirs = [waiting[p] for p in partners[m]]
        if all(t <= x for x in theirs):  # type: ignore[operator]
            ahead = min(min(theirs, default=NEVER_US), t + MAX_AHEAD_US)  # type: ignore[type-var]
            out.append(Release(m, t, ahead if t not in theirs else t))
    return tuple(out)


class LockstepClock:
    """The `Clock` of one member: now() is the granted simulated time, wall() the run's epoch plus it."""

    lockstep = True

    def __init__(self, session: zenoh.Session, swarm_id: str, member: str, epoch_s: float,
                 stopping: Callable[[], bool] = lambda: False) -> None:
        self.member, self.epoch_s, self.stopping = member, epoch_s, stopping
        self._now_us = 0
        self._granted_us = 0
        self._horizon_us = 0  # the latest grant's horizon
        self._want_us = 0  # the wake this member waits for: a grant before it does not wake the waiting thread
        self._ahead_us = 0  # this member's own wakes before this need no round: nothing can reach it before
        self._seq = 0
        self.rounds = 0  # waits published (wakes run ahead need none)
        self._cond = threading.Condition()
        self.dropped = 0
        self._last_grant_real = time.monotonic()
        self._pub = session.declare_publisher(wait_key(swarm_id, member), congestion_control=zenoh.CongestionControl.BLOCK)
        self._ended = False
        # direct: the grant wakes this process from Zenoh's receiving thread, without a Python thread in between
        self._sub = session.declare_subscriber(grant_key(swarm_id, member),
                                               zenoh.handlers.Callback(self._on_grant, indirect=False))
        self._end_sub = session.declare_subscriber(end_key(swarm_id),
                                                   zenoh.handlers.Callback(self._on_end, indirect=False))

    def _on_end(self, sample: zenoh.Sample) -> None:
        if sample.payload.to_bytes() != END_PAYLOAD:
            self.dropped += 1
            return
        with self._cond:
            self._ended = True
            self._cond.notify_all()

    def _on_grant(self, sample: zenoh.Sample) -> None:
        try:
            g = Grant.decode(sample.payload.to_bytes())
        except ValueError:
            self.dropped += 1
            return
        with self._cond:
            self._last_grant_real = time.monotonic()
            if g.t_us > self._granted_us:
                self._granted_us, self._horizon_us = g.t_us, g.horizon_us
                if g.t_us >= self._want_us:
                    self._cond.notify_all()

    def now(self) -> float:
        return self._now_us * 1e-6

    def wall(self) -> float:
        return self.epoch_s + self._now_us * 1e-6

    def sleep_until(self, t: float) -> None:
        """Finished with everything before `t`: wait until the swarm's time reaches it (or we are stopping)."""
        want = to_us(t)
        if want <= self._now_us:
            return
        if want < self._ahead_us:  # every member it talks with waits for a later time: nothing can reach it
            self._now_us = want
            return
        self._seq += 1
        self.rounds += 1
        with self._cond:
            self._want_us = want
        self._pub.put(Wait(self._seq, want).encode())
        with self._cond:
            while self._granted_us < want:
                # A stopping process (its vehicle landing) keeps stepping; it stops waiting only once the
                # swarm's clock has ended (or has said nothing to it for QUIET_S: a launcher gone without a word).
                if self.stopping() and (self._ended or time.monotonic() - self._last_grant_real > QUIET_S):
                    return
                self._cond.wait(STOP_POLL_S)
            # A grant on this member's key is for its own wait: the coordinator releases it once per wait.
            self._ahead_us = self._horizon_us if self._granted_us == want else 0
        self._now_us = want

    def join(self) -> None:
        """Wait for every member before doing anything: no process talks before all are listening (a datagram
        sent at time 0 to a socket not yet bound would be lost on one run and not on the next)."""
        self.sleep_until(JOIN_S)

    def close(self) -> None:
        """This member leaves: the swarm no longer waits for it."""
        self._seq += 1
        try:
            self._pub.put(Wait(self._seq, NEVER_US).encode())
        finally:
            self._sub.undeclare()
            self._end_sub.undeclare()
            self._pub.undeclare()


class Coordinator:
    """The launcher's side: once every member is waiting, releases the members `next_releases` names (a round)."""

    def __init__(self, session: zenoh.Session, swarm_id: str, members: Iterable[str]) -> None:
        self.swarm_id, self._session, self._ended = swarm_id, session, False
        self._waiting: dict[str, int | None] = {m: None for m in members}  # None: running its step
        self._partners = {m: tuple(p for p in self._waiting if p != m and talk(m, p)) for m in self._waiting}
        self._lock = threading.Lock()
        block = zenoh.CongestionControl.BLOCK
        self._grant = {m: session.declare_publisher(grant_key(swarm_id, m), congestion_control=block)
                       for m in self._waiting}
        self.now_us = 0
        self.grants = 0
        self.dropped = 0
        self.started_wall = time.monotonic()
        # direct: the last member's wait is answered from Zenoh's receiving thread (a put, never a blocking call)
        self._sub = session.declare_subscriber(f"swarm/{swarm_id}/clock/wait/*",
                                               zenoh.handlers.Callback(self._on_wait, indirect=False))

    def _on_wait(self, sample: zenoh.Sample) -> None:
        member = str(sample.key_expr).rsplit("/", 1)[-1]
        try:
            w = Wait.decode(sample.payload.to_bytes())
        except ValueError:
            self.dropped += 1
            return
        self._update(member, w.t_us)

    def leave(self, member: str) -> None:
        """A member whose process has ended (the launcher saw it exit)."""
        self._update(member, NEVER_US)

    def _update(self, member: str, t_us: int) -> None:
        with self._lock:
            if member not in self._waiting:
                self.dropped += 1  # not one of this swarm's processes
                return
            self._waiting[member] = t_us
            released = next_releases(self._waiting, self._partners)
            if not released:
                return  # a member is still running its step, or everyone has left
            self.grants += 1
            for r in released:
                self._waiting[r.member] = None  # released: running until it waits again
                self.now_us = max(self.now_us, r.t_us)
            for r in released:
                self._grant[r.member].put(Grant(self.grants, r.t_us, r.horizon_us).encode())

    @property
    def sim_s(self) -> float:
        return self.now_us * 1e-6

    def real_time_factor(self) -> float:
        wall = time.monotonic() - self.started_wall
        return self.sim_s / wall if wall > 0 else 0.0

    def end(self) -> None:
        """The run is over (say it before the children are stopped, while the router still carries it): a member
        told to stop stops waiting at once, instead of for its next grant."""
        if not self._ended:
            self._ended = True
            self._session.put(end_key(self.swarm_id), END_PAYLOAD)

    def close(self) -> None:
        try:
            self.end()
        finally:
            self._sub.undeclare()
            for pub in self._grant.values():
                pub.undeclare()
