"""The live side of the web view: the agents' status stream, the synchronised start and the launcher's
topology service.

Every stream is read from a ring of one (Zenoh keeps the newest sample; Python touches only what a frame
uses), so the web view never holds a publisher up. The leader is drawn at p0(t) from the scenario's
trajectory and the synchronised start, which is what the leader process publishes (and what the
launcher's table and the summary compare against); the 50 Hz leader stream itself is not read, which
keeps the view's CPU low. The launcher's topology status is asked for when something changed: a new
version published, an acknowledgement, a liveliness token, an edit from a page (and every few seconds).
Edits go through `gcs.topology.client.submit`, the path `gcs topology` takes; Land all / Hold all are
`SwarmCommand`s on the swarm's command key.
"""
from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from typing import Callable, Generic, TypeVar

import numpy as np
import zenoh

from gcs.bus import keys
from gcs.bus.agent_bus import START_MAX_BYTES
from gcs.bus.messages import (MAX_JSON_BYTES, AgentStatus, MessageError, ProposalReply, StartSignal, SwarmCommand,
                              TopologyStatus)
from gcs.scenario.model import Scenario
from gcs.scenario.topology import MAX_DOCUMENT_BYTES
from gcs.topology.client import SwarmUnreachable, query_status, submit

from .view import (PLOT_WINDOW_S, AgentView, EditRecord, Frame, TopologyView, Track, WebRequestError,
                   acknowledged, errors, hello, history, placed)

log = logging.getLogger(__name__)
T = TypeVar("T")
LOGGED_DROPS = 3
STATUS_HZ_MAX = 20.0  # agents send status at ~10 Hz; the tracks are sized for twice that
TOPOLOGY_REFRESH_S = 2.0  # the launcher's topology status is asked for at least this often
ACK_MAX_BYTES = 1024
TOPOLOGY_REFRESH_FAST_S = 0.01  # while an edit waits for its acknowledgements, or a new version was published
EDIT_WAIT_S = 5.0  # an edit's acknowledgements are awaited this long at the fast rate


class Polled(Generic[T]):
    """The newest sample on one key, size-checked and decoded when taken; a bad one is dropped and counted."""

    def __init__(self, session: zenoh.Session, key: str, decode: Callable[[bytes], T], max_bytes: int) -> None:
        self.key, self._decode, self._max = key, decode, max_bytes
        self.dropped = 0
        self._sub = session.declare_subscriber(key, zenoh.handlers.RingChannel(1))

    def take(self) -> T | None:
        sample = self._sub.try_recv()
        if sample is None:
            return None
        try:
            if len(sample.payload) > self._max:
                raise MessageError(f"{len(sample.payload)} bytes, more than the {self._max} this key carries")
            return self._decode(sample.payload.to_bytes())
        except (MessageError, ValueError, TypeError, OverflowError, RecursionError) as exc:
            self.dropped += 1
            if self.dropped <= LOGGED_DROPS:
                log.warning("dropped a sample on %s: %s", self.key, str(exc)[:200])
            return None

    def close(self) -> None:
        self._sub.undeclare()


class LiveSource:
    """What the server shows of a flying swarm, and how the page's edits and commands reach it."""

    mode = "live"

    def __init__(self, session: zenoh.Session, scenario: Scenario, wall: Callable[[], float] = time.time) -> None:
        self.session, self.sc, self._wall = session, scenario, wall
        sid = scenario.swarm_id
        self._status = {a.id: Polled(session, keys.status(sid, a.id), AgentStatus.decode, MAX_JSON_BYTES)
                        for a in scenario.agents}
        self._start = Polled(session, keys.start(sid), StartSignal.decode, START_MAX_BYTES)
        self._published = Polled(session, keys.topology(sid), bytes, MAX_DOCUMENT_BYTES)
        self._acks = Polled(session, keys.topology_ack(sid, "*"), bytes, ACK_MAX_BYTES)
        self._alive_sub: zenoh.Subscriber | None = None
        self._commands = session.declare_publisher(keys.command(sid), congestion_control=zenoh.CongestionControl.BLOCK)
        self.offsets = {a.id: np.array(a.offset_m, dtype=float) for a in scenario.agents}
        self.epoch = wall()  # the page's clock: seconds since this view started
        self.t0: float | None = None
        self.latest: dict[int, AgentStatus] = {}
        self._views: dict[int, dict] = {}  # id -> frame entry of its latest status (made once per status)
        self.tracks = {a.id: deque(maxlen=int(PLOT_WINDOW_S * STATUS_HZ_MAX)) for a in scenario.agents}
        self.topology = TopologyView(None, "asking the launcher for the topology")
        self._topology_text = self.topology.encode()
        self.last_edit: EditRecord | None = None
        self._refresh_now = asyncio.Event()
        self._frame: tuple[int, str] | None = None
        self._command_seq = 0

    # -- the page's side ----------------------------------------------------------------------------
    def hello(self, editable: bool) -> str:
        return hello(self.sc, self.mode, editable)

    def new_client(self) -> None:
        return None  # live pages share one clock: no per-page state

    def advance(self, state: None, _dt: float) -> None:
        return state

    def step(self, _dt: float) -> None:
        """Take whatever arrived since the last frame."""
        start = self._start.take()
        if start is not None:
            self.t0 = start.t0
        published, acknowledged_ = self._published.take(), self._acks.take()
        if published is not None or acknowledged_ is not None:  # ask the launcher now, not at the next period
            self._refresh_now.set()
        for aid, sub in self._status.items():
            st = sub.take()
            if st is None or len(st.p) != 3 or len(st.p_hat) != 3:
                continue
            self.latest[aid] = st
            form, obs = errors(st.p, st.p_hat, self.offsets[aid], self._p0_at(st.t))
            self.tracks[aid].append((st.t - self.epoch, form, obs, tuple(st.p)))
            self._views[aid] = AgentView(
                id=aid, seq=st.seq, t=st.t - self.epoch, p=st.p, p_hat=st.p_hat, slot=None, form_m=form, obs_m=obs,
                mode=st.mode, armed=st.armed, phase=st.phase, loop_hz=st.loop_hz, topology_version=st.topology_version,
                stale=st.stale_neighbours).as_dict()

    def _p0_at(self, wall: float) -> np.ndarray:
        """p0 at a wall time, as the launcher's table computes it (the trajectory at the flight time)."""
        return self.sc.leader.trajectory.sample(wall - self.t0 if self.t0 is not None else -1.0)[0]

    def frame(self, seq: int, _state: None = None) -> str:
        if self._frame is not None and self._frame[0] == seq:
            return self._frame[1]  # one encoding per tick, however many pages
        now = self._wall()
        st = self.topology.status
        leader_gone = st is not None and 0 in st.lost.get("leader", []) and 0 not in st.alive.get("leader", [])
        p0 = None if leader_gone else self._p0_at(now)
        agents = []
        for aid in self.sc.ids:
            view = self._views.get(aid)
            if view is None:
                continue
            agents.append(placed(view, self.offsets[aid] + p0 if p0 is not None else None, now - self.latest[aid].t))
        text = Frame(seq, now - self.epoch, now - self.t0 if self.t0 is not None else None,
                     p0, tuple(agents)).encode()
        self._frame = (seq, text)
        return text

    def history(self, _state: None = None) -> str:
        tracks = {}
        for aid, rows in self.tracks.items():
            if rows:
                t, form, obs, p = zip(*rows)
                tracks[aid] = Track(t, form, obs, p)
        return history(tracks)

    def topology_message(self, _state: None = None) -> str:
        return self._topology_text

    def control(self, state: None, _msg: dict) -> tuple[None, bool]:
        return state, False

    # -- edits and commands: Zenoh calls that block, run in a worker thread ---------------------------
    async def edit(self, edit: dict, force: bool) -> ProposalReply:
        """Through `submit`, the path of `gcs topology`; then the acknowledgements are watched closely."""
        requested = self._wall()
        alive = self.topology.status.alive.get("agent", []) if self.topology.status else []
        reply = await asyncio.to_thread(submit, self.session, self.sc, edit, force)
        if reply.ok:
            self.last_edit = EditRecord(reply.version, requested, reply.published_wall, tuple(alive or self.sc.ids))
            self._refresh_now.set()
        return reply

    async def command(self, name: str) -> None:
        if name not in (SwarmCommand.LAND, SwarmCommand.HOLD):
            raise WebRequestError(f"unknown command {name!r}")
        self._command_seq += 1
        payload = SwarmCommand(name, self._command_seq, self._wall()).encode()
        await asyncio.to_thread(self._commands.put, payload)
        log.warning("swarm command sent from the web view: %s", name)

    # -- the launcher's topology status, refreshed in the background ------------------------------------
    def _fetch(self) -> TopologyStatus:
        return query_status(self.session, self.sc)

    async def run(self, changed: Callable[[], None]) -> None:
        """Keep the topology view fresh; `changed` is called when it changes (the pages get it at once)."""
        loop = asyncio.get_running_loop()

        def token_changed(_sample: zenoh.Sample) -> None:  # a Zenoh thread: only wake the loop
            try:
                loop.call_soon_threadsafe(self._refresh_now.set)
            except RuntimeError:  # the loop is closing
                pass

        self._alive_sub = self.session.liveliness().declare_subscriber(keys.alive_all(self.sc.swarm_id), token_changed)
        try:
            while True:
                self._refresh_now.clear()  # what arrives during the query triggers the next one
                await self._refresh(changed)
                waiting = (self.last_edit is not None and self.last_edit.to_all_acks_ms is None
                           and self._wall() - self.last_edit.requested_wall < EDIT_WAIT_S)
                try:
                    await asyncio.wait_for(self._refresh_now.wait(),
                                           TOPOLOGY_REFRESH_FAST_S if waiting else TOPOLOGY_REFRESH_S)
                except asyncio.TimeoutError:
                    pass
        finally:
            self._alive_sub.undeclare()
            self._alive_sub = None

    async def _refresh(self, changed: Callable[[], None]) -> None:
        before = self._topology_text
        try:
            st = await asyncio.to_thread(self._fetch)
            if self.last_edit is not None:
                self.last_edit = acknowledged(self.last_edit, st)
            self.topology = TopologyView(st, last_edit=self.last_edit)
        except SwarmUnreachable as exc:
            self.topology = TopologyView(None, str(exc), self.last_edit)
        self._topology_text = self.topology.encode()
        if self._topology_text != before:
            changed()

    @property
    def dropped(self) -> int:
        return sum(s.dropped for s in [*self._status.values(), self._start, self._published, self._acks])

    def close(self) -> None:
        for sub in [*self._status.values(), self._start, self._published, self._acks]:
            sub.close()
        if self._alive_sub is not None:
            self._alive_sub.undeclare()
        self._commands.undeclare()

