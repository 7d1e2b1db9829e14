"""`gcs sim`'s links: the scenario's `links:` model applied to every message of the closed loop, through
the same `Channel` the relay and the agents' delay lines use. Each link direction holds its messages
until they arrive; a reader takes the newest arrived (by when it was sent, as the agent keeps the newest
sample, or by arrival for setpoints, as a vehicle applies whatever arrives last)."""
from __future__ import annotations

import heapq
from typing import Any

from gcs.bus.link_channel import Channel, link_seed
from gcs.scenario.impairments import LEADER, LinksSpec
from gcs.scenario.model import Scenario, ScenarioError


class Line:
    """One direction of one link: messages in flight, the newest delivered one."""

    def __init__(self, channel: Channel | None) -> None:
        self.channel = channel
        self._pending: list[tuple[float, int, float, Any]] = []  # (arrival, n, sent, payload)
        self._n = 0
        self.latest: tuple[float, Any] | None = None  # (sent, payload) of the newest delivered by send time
        self.last_arrived: Any = None  # the payload that arrived last (what a vehicle holds)

    def send(self, t: float, payload: Any, t_rel: float) -> None:
        arrivals = [t] if self.channel is None else self.channel.fates(t, t_rel)
        for a in arrivals:
            self._n += 1
            heapq.heappush(self._pending, (a, self._n, t, payload))

    def deliver(self, now: float) -> bool:
        """Deliver what has arrived by `now`; True if anything did."""
        got = False
        while self._pending and self._pending[0][0] <= now + 1e-12:
            _, _, sent, payload = heapq.heappop(self._pending)
            self.last_arrived, got = payload, True
            if self.latest is None or sent > self.latest[0]:
                self.latest = (sent, payload)
        return got

    def next_arrival(self) -> float:
        return self._pending[0][0] if self._pending else float("inf")


def _channel(links: LinksSpec, imp, *identity: object) -> Channel | None:
    return Channel(imp, link_seed(links.seed, *identity)) if imp.active else None


class SimLinks:
    """Every link of the scenario: per agent its telemetry (down) and setpoints (up), per Zenoh edge its
    estimates and the leader's samples (created on first use, as agents subscribe)."""

    def __init__(self, scenario: Scenario) -> None:
        links = scenario.links
        zenoh_blackout = {r for (r, _), imp in links.zenoh_edges.items() if imp.blackouts} | {
            r for r, imp in links.zenoh_agents.items() if imp.blackouts}
        for aid in scenario.ids:  # each spec once, not every pair: O(N + edges given)
            if links.mavlink(aid).up.blackouts or links.mavlink(aid).down.blackouts or aid in zenoh_blackout or \
                    links.zenoh_default.blackouts:
                raise ScenarioError(f"{scenario.source}: links (agent {aid}) blackouts: gcs sim models no flight modes, "
                                    "so a link outage (offboard-loss failsafe, HOLD, re-engagement) needs gcs up")
        self.links = links
        self.down = {a: Line(_channel(links, links.mavlink(a).down, "mavlink", a, "down")) for a in scenario.ids}
        self.up = {a: Line(_channel(links, links.mavlink(a).up, "mavlink", a, "up")) for a in scenario.ids}
        self._edges: dict[tuple[int, int], Line] = {}

    def edge(self, receiver: int, sender: int) -> Line:
        line = self._edges.get((receiver, sender))
        if line is None:
            line = Line(_channel(self.links, self.links.zenoh(receiver, sender), "zenoh", receiver, sender))
            self._edges[(receiver, sender)] = line
        return line

    def uplink_estimate(self, aid: int) -> float:
        """What the agent's TIMESYNC would measure as half its round trip (mean delays, no queueing)."""
        m = self.links.mavlink(aid)
        return 0.5 * (m.up.delay_ms + m.down.delay_ms) * 1e-3

    def stats(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for aid in self.up:
            for name, line in (("up", self.up[aid]), ("down", self.down[aid])):
                if line.channel is not None:
                    out[f"{aid}/{name}"] = line.channel.stats.as_dict()
        for (r, s), line in self._edges.items():
            if line.channel is not None:
                out[f"{r}<-{'leader' if s == LEADER else s}"] = line.channel.stats.as_dict()
        return out
