"""`gcs foxglove` (and `gcs up --foxglove`): a flying swarm, live, in Foxglove or Lichtblick, over the Foxglove
WebSocket protocol (foxglove-sdk's server), on the channels `run.mcap` has (`gcs.report.foxglove_channels`).

It reads what the web view reads, over Zenoh as `cli`: each agent's status line (its position and its
observer's estimate), the synchronised start, and the published topology documents; the leader and the slots
are p0(t) from the scenario's trajectory, as the launcher's table computes them. The agents' channels go out
at LIVE_RATE_HZ, the scene every SCENE_EVERY of those. Read-only: it offers no service and takes no input."""
from __future__ import annotations

import functools
import logging
import time
from typing import Callable

import foxglove
import numpy as np
import zenoh

from gcs.bus import keys
from gcs.bus.agent_bus import START_MAX_BYTES
from gcs.bus.messages import MAX_JSON_BYTES, AgentStatus, StartSignal
from gcs.bus.session import open_session, session_spec_for
from gcs.report.foxglove_channels import AgentSample, GraphView, SwarmChannels
from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario
from gcs.scenario.topology import MAX_DOCUMENT_BYTES, TopologyDoc
from gcs.topology.client import SwarmUnreachable, query_status

from .live import Polled

log = logging.getLogger(__name__)
announce = functools.partial(print, flush=True)

LIVE_RATE_HZ = 20.0
SCENE_EVERY = 4


def _view(doc: TopologyDoc) -> GraphView:
    return GraphView.of(doc.version, doc.graph)


class FoxgloveFeed:
    """What arrived on the bus since the last step, onto the channels; `step(now)` is one period."""

    def __init__(self, session: zenoh.Session, scenario: Scenario, channels: SwarmChannels,
                 initial: TopologyDoc | None = None) -> None:
        self.sc, self.channels = scenario, channels
        sid = scenario.swarm_id
        self._status = {a.id: Polled(session, keys.status(sid, a.id), AgentStatus.decode, MAX_JSON_BYTES)
                        for a in scenario.agents}
        self._start = Polled(session, keys.start(sid), StartSignal.decode, START_MAX_BYTES)
        c = scenario.control
        self._docs = Polled(session, keys.topology(sid), lambda b: TopologyDoc.from_json(
            b, scenario.ids, 1.0 / c.rate_hz, c.observer, c.observer_order), MAX_DOCUMENT_BYTES)
        self.offsets = {a.id: np.array(a.offset_m, dtype=float) for a in scenario.agents}
        self.latest: dict[int, AgentStatus] = {}
        self.t0: float | None = None
        self.graph = _view(initial or TopologyDoc(1, scenario.topology))
        self._graph_sent = False
        self.steps = 0

    def _p0(self, wall: float) -> np.ndarray:
        return self.sc.leader.trajectory.sample(wall - self.t0 if self.t0 is not None else -1.0)[0]

    def step(self, now: float) -> None:
        start = self._start.take()
        if start is not None:
            self.t0 = start.t0
        doc = self._docs.take()
        if doc is not None and doc.version >= self.graph.version:
            self.graph, self._graph_sent = _view(doc), False
        for aid, sub in self._status.items():
            st = sub.take()
            if st is not None and len(st.p) == 3 and len(st.p_hat) == 3:
                self.latest[aid] = st
        t_ns = int(now * 1e9)
        p0 = self._p0(now)
        if not self._graph_sent:
            self.channels.topology(t_ns, self.graph)
            self._graph_sent = True
        samples = [AgentSample(agent_id=aid, p=np.asarray(st.p, dtype=float), q_wxyz=None,
                               p_hat=np.asarray(st.p_hat, dtype=float), slot=self._p0(st.t) + self.offsets[aid],
                               engaged=st.engaged_t is not None) for aid, st in sorted(self.latest.items())]
        self.channels.agents(t_ns, samples, p0)
        if self.steps % SCENE_EVERY == 0:
            self.channels.scene(t_ns, samples, p0, self.graph)
        self.steps += 1

    @property
    def dropped(self) -> int:
        return sum(s.dropped for s in [*self._status.values(), self._start, self._docs])

    def close(self) -> None:
        for sub in [*self._status.values(), self._start, self._docs]:
            sub.close()


def serve_foxglove(scenario: Scenario, session: zenoh.Session, host: str, port: int, stop: Callable[[], bool],
                   clock: Callable[[], float] = time.time, sleep: Callable[[float], None] = time.sleep) -> int:
    """Serve until `stop()`; the bound port is announced (port 0: any free one)."""
    context = foxglove.Context()
    server = foxglove.start_server(name=f"swarmlink {scenario.name}", host=host, port=port, context=context)
    try:
        channels = SwarmChannels(scenario.ids, context)
        try:
            initial = query_status(session, scenario).doc
        except SwarmUnreachable as exc:
            log.info("no topology from the launcher yet (%s): the scenario's until one is published", exc)
            initial = None
        feed = FoxgloveFeed(session, scenario, channels, initial)
        announce(f"foxglove: ws://{host}:{server.port} (Foxglove or Lichtblick: Open connection, Foxglove WebSocket)")
        if host not in ("127.0.0.1", "::1", "localhost"):
            log.warning("the Foxglove server on %s serves the swarm's state, read-only, to anyone who reaches it",
                        host)
        period = 1.0 / LIVE_RATE_HZ
        next_t = clock()
        try:
            while not stop():
                feed.step(clock())
                next_t += period
                delay = next_t - clock()
                if delay > 0:
                    sleep(delay)
                else:
                    next_t = clock()  # behind: keep the period, skip what was missed
        finally:
            feed.close()
            channels.close()
    finally:
        server.stop()
    return 0


def run_foxglove_live(scenario: Scenario, host: str, port: int, stop: StopFlag, zenoh_mode: str | None = None,
                      zenoh_connect: tuple[str, ...] = ()) -> int:
    spec = session_spec_for(scenario.zenoh, role="cli", mode=zenoh_mode, connect=zenoh_connect)
    with open_session(spec) as session:
        return serve_foxglove(scenario, session, host, port, stop.is_set)
