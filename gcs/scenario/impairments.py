"""The `links:` section: what each link of the swarm suffers (delay, jitter, loss, bursts, duplication,
reordering, blackouts), for the MAVLink link of every agent (each direction) and every Zenoh edge
(agent i hearing j, and hearing the leader). Defaults for every link, overrides per agent and per edge.
Typed here, read by `read_links`; applied by `gcs up` (a UDP relay, and the receiving agent's bus) and
by `gcs sim`, both through `gcs.bus.link_channel`.

  links:
    seed: 0
    mavlink: {delay_ms: 30, jitter_ms: 10, jitter: normal, loss: 0.1,
              burst: {p_enter: 0.05, p_leave: 0.5, loss_in_burst: 1.0},   # Gilbert-Elliott
              duplicate: 0.0, reorder: 0.0, blackouts: [{at_s: 10, for_s: 2}],
              up: {...}, down: {...}}             # per direction: up = setpoints, down = telemetry
    zenoh: {delay_ms: 0, loss: 0.0}               # every Zenoh edge
    agents: {2: {mavlink: {...}, zenoh: {...}}}   # one agent's MAVLink link / the edges it receives
    edges: [{receiver: 1, sender: leader, delay_ms: 50}]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

LEADER = 0  # the sender id of the leader link
JITTER_KINDS = ("normal", "uniform")


@dataclass(frozen=True)
class Blackout:
    at_s: float  # seconds after the synchronised start
    for_s: float

    def covers(self, t_rel: float) -> bool:
        return self.at_s <= t_rel < self.at_s + self.for_s


@dataclass(frozen=True)
class Burst:
    """Gilbert-Elliott: per message, good -> bad with p_enter, bad -> good with p_leave; in the bad state a
    message is lost with loss_in_burst (in the good state with the link's `loss`)."""

    p_enter: float
    p_leave: float
    loss_in_burst: float = 1.0

    @property
    def mean_loss(self) -> float:
        bad = self.p_enter / (self.p_enter + self.p_leave)
        return bad * self.loss_in_burst


@dataclass(frozen=True)
class Impairment:
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    jitter: str = "normal"  # normal: standard deviation jitter_ms; uniform: +/- jitter_ms
    loss: float = 0.0
    burst: Burst | None = None
    duplicate: float = 0.0
    reorder: float = 0.0  # probability that a message is held back by one extra delay (arrives late)
    blackouts: tuple[Blackout, ...] = ()

    @property
    def active(self) -> bool:
        return bool(self.delay_ms or self.jitter_ms or self.loss or self.burst or self.duplicate or self.reorder
                    or self.blackouts)

    def describe(self) -> str:
        if not self.active:
            return "clean"
        parts = []
        if self.delay_ms or self.jitter_ms:
            parts.append(f"{self.delay_ms:g} ms" + (f" +/-{self.jitter_ms:g} ({self.jitter})" if self.jitter_ms else ""))
        if self.loss:
            parts.append(f"loss {100 * self.loss:g} %")
        if self.burst:
            parts.append(f"bursts (GE {self.burst.p_enter:g}/{self.burst.p_leave:g}, ~{100 * self.burst.mean_loss:.0f} %)")
        if self.duplicate:
            parts.append(f"dup {100 * self.duplicate:g} %")
        if self.reorder:
            parts.append(f"reorder {100 * self.reorder:g} %")
        parts += [f"blackout {b.for_s:g} s at {b.at_s:g} s" for b in self.blackouts]
        return ", ".join(parts)

    def as_dict(self) -> dict[str, Any]:
        return {"delay_ms": self.delay_ms, "jitter_ms": self.jitter_ms, "jitter": self.jitter, "loss": self.loss,
                "burst": None if self.burst is None else vars(self.burst), "duplicate": self.duplicate,
                "reorder": self.reorder, "blackouts": [vars(b) for b in self.blackouts]}


@dataclass(frozen=True)
class MavlinkImpairment:
    up: Impairment = field(default_factory=Impairment)  # agent -> vehicle (setpoints, commands)
    down: Impairment = field(default_factory=Impairment)  # vehicle -> agent (telemetry)

    @property
    def active(self) -> bool:
        return self.up.active or self.down.active


@dataclass(frozen=True)
class LinksSpec:
    seed: int = 0
    mavlink_default: MavlinkImpairment = field(default_factory=MavlinkImpairment)
    mavlink_agents: dict[int, MavlinkImpairment] = field(default_factory=dict)
    zenoh_default: Impairment = field(default_factory=Impairment)
    zenoh_agents: dict[int, Impairment] = field(default_factory=dict)  # every edge the agent receives
    zenoh_edges: dict[tuple[int, int], Impairment] = field(default_factory=dict)  # (receiver, sender or LEADER)

    def mavlink(self, agent_id: int) -> MavlinkImpairment:
        return self.mavlink_agents.get(agent_id, self.mavlink_default)

    def zenoh(self, receiver: int, sender: int) -> Impairment:
        """The edge `receiver` hears `sender` on (LEADER for the leader link)."""
        return self.zenoh_edges.get((receiver, sender), self.zenoh_agents.get(receiver, self.zenoh_default))

    @property
    def mavlink_active(self) -> bool:
        return self.mavlink_default.active or any(m.active for m in self.mavlink_agents.values())

    @property
    def zenoh_active(self) -> bool:
        return (self.zenoh_default.active or any(z.active for z in self.zenoh_agents.values())
                or any(z.active for z in self.zenoh_edges.values()))

    @property
    def active(self) -> bool:
        return self.mavlink_active or self.zenoh_active

    def describe(self, ids: tuple[int, ...]) -> list[str]:
        """One line per distinct impairment in force (for the live table and summary.json)."""
        lines = []
        for aid in ids:
            m = self.mavlink(aid)
            if m.active:
                lines.append(f"agent {aid} MAVLink up: {m.up.describe()}; down: {m.down.describe()}")
        if self.zenoh_default.active:
            lines.append(f"every Zenoh edge: {self.zenoh_default.describe()}")
        for aid, z in sorted(self.zenoh_agents.items()):
            lines.append(f"Zenoh edges into agent {aid}: {z.describe()}")
        for (r, s), z in sorted(self.zenoh_edges.items()):
            lines.append(f"Zenoh edge {r} <- {'leader' if s == LEADER else s}: {z.describe()}")
        return lines

    def as_dict(self, ids: tuple[int, ...]) -> dict[str, Any]:
        return {"seed": self.seed, "active": self.active,
                "mavlink": {str(a): {"up": self.mavlink(a).up.as_dict(), "down": self.mavlink(a).down.as_dict()}
                            for a in ids if self.mavlink(a).active},
                "zenoh_default": self.zenoh_default.as_dict(),
                "zenoh_agents": {str(a): z.as_dict() for a, z in self.zenoh_agents.items()},
                "zenoh_edges": {f"{r}<-{'leader' if s == LEADER else s}": z.as_dict()
                                for (r, s), z in self.zenoh_edges.items()},
                "summary": self.describe(ids)}
