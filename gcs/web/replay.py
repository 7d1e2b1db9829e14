"""The replay side of the web view: a finished run directory, shown through the same frames as a live swarm.

The per-agent records (`RunRecords`: a CSV per agent, or a large swarm's agents.npz), the run's own scenario
(its leader trajectory gives p0, as in the report) and summary.json (the topology versions, their publication
and acknowledgement times) are the only sources. Each page has its own playback clock, moved by the page's slider.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gcs.bus.messages import ProposalReply, TopologyStatus
from gcs.scenario.records import AgentTable
from gcs.scenario.run_records import RunRecords
from gcs.report.run_data import SUMMARY_FILE, ReportError, leader_path, load_scenario_of_run
from gcs.scenario.topology import TopologyDoc, TopologyError

from .view import (HISTORY_HZ, PLOT_WINDOW_S, AgentView, Frame, Playback, TopologyView, Track, WebRequestError,
                   hello, history)

GONE_S = 1.0  # an agent whose records stopped this long ago is drawn as gone
RATE_WINDOW = 100  # control periods averaged for the loop-rate badge


@dataclass(frozen=True, kw_only=True)
class Series:
    """One agent's records on the flight clock (s since the synchronised start)."""

    id: int
    offset: np.ndarray
    t: np.ndarray  # (T,) time of the state each tick used
    p: np.ndarray  # (T, 3)
    p_hat: np.ndarray
    form: np.ndarray  # (T,) ||p - f - p0(t)||
    obs: np.ndarray  # (T,) ||phat - f - p0(t)||
    mode: np.ndarray
    armed: np.ndarray
    phase: np.ndarray
    loop_hz: np.ndarray  # (T,) over the last RATE_WINDOW periods

    def row_at(self, t: float) -> int | None:
        """The last row at or before t, or None if the agent has no record near t."""
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        if k < 0 or t > self.t[-1] + GONE_S:
            return None
        return k


def loop_rate(period_ms: np.ndarray) -> np.ndarray:
    finite = np.isfinite(period_ms)
    total = np.concatenate([[0.0], np.cumsum(np.where(finite, period_ms, 0.0))])
    count = np.concatenate([[0], np.cumsum(finite)])
    k = np.arange(1, len(period_ms) + 1)
    lo = np.maximum(k - RATE_WINDOW, 0)
    span, n = total[k] - total[lo], count[k] - count[lo]
    return np.where(span > 0, 1000.0 * n / np.where(span > 0, span, 1.0), 0.0)


def _series(scenario, agent_id: int, d: AgentTable, t0_wall: float) -> Series:
    t = d.t_state - t0_wall
    offset = np.array(scenario.agent(agent_id).offset_m, dtype=float)
    p0 = leader_path(scenario, t)
    return Series(id=agent_id, offset=offset, t=t, p=d.p, p_hat=d.p_hat,
                  form=np.linalg.norm(d.p - offset - p0, axis=1), obs=np.linalg.norm(d.p_hat - offset - p0, axis=1),
                  mode=d.mode, armed=d.armed, phase=d.phase, loop_hz=loop_rate(d.period_ms))


@dataclass(frozen=True)
class Version:
    version: int
    t: float  # published (flight time)
    doc: TopologyDoc
    acks: dict[int, float]  # agent id -> flight time of its acknowledgement
    recorded: bool  # False: the run did not record this version's graph (the previous one is drawn)


def versions(scenario, summary: dict[str, Any], t0_wall: float) -> list[Version]:
    """The topology versions of a run from summary.json (documents recorded per change; older runs only
    have the final one)."""
    topo = summary.get("topology") or {}
    final = (topo.get("final") or {}).get("doc")
    out: list[Version] = []
    for ch in topo.get("changes") or []:
        try:
            version, published = int(ch["version"]), float(ch["published_wall"])
            raw = ch.get("doc") or (final if final and final.get("version") == version else None)
            if raw is not None:
                doc, recorded = TopologyDoc.from_json(json.dumps(raw), scenario.ids), True
            elif version == 1:
                doc, recorded = TopologyDoc(1, scenario.topology), True
            else:
                doc, recorded = (out[-1].doc if out else TopologyDoc(1, scenario.topology)), False
            acks = {int(k): published + float(v) / 1000.0 - t0_wall for k, v in ch.get("apply_latency_ms", {}).items()}
        except (KeyError, TypeError, ValueError, TopologyError) as exc:
            raise ReportError(f"{SUMMARY_FILE}: topology change {str(ch)[:80]} does not read: {exc}") from exc
        out.append(Version(version, published - t0_wall, doc, acks, recorded))
    # no record of the topology (a `gcs sim` run): every agent flew the scenario's graph from the start
    return out or [Version(1, float("-inf"), TopologyDoc(1, scenario.topology), dict.fromkeys(scenario.ids, float("-inf")),
                           True)]


class ReplaySource:
    mode = "replay"

    def __init__(self, run_dir: Path) -> None:
        run_dir = Path(run_dir)
        if not (run_dir / SUMMARY_FILE).exists():
            raise ReportError(f"{run_dir}: not a finished run directory (no {SUMMARY_FILE})")
        self.run_dir = run_dir
        self.sc = load_scenario_of_run(run_dir)
        try:
            summary = json.loads((run_dir / SUMMARY_FILE).read_text())
        except (OSError, ValueError) as exc:
            raise ReportError(f"{run_dir / SUMMARY_FILE}: cannot read: {exc}") from exc
        tables = {}
        try:
            records = RunRecords(run_dir)
        except ValueError as exc:  # an agents.npz that does not load
            raise ReportError(f"{run_dir}: the records cannot be read: {exc}") from exc
        for a in self.sc.agents:
            if records.has_table(a.id):
                try:
                    d = records.table(a.id)
                except (OSError, ValueError, IndexError, KeyError) as exc:
                    raise ReportError(f"{run_dir}: agent {a.id}'s records (agent_{a.id}.csv or agents.npz) cannot be read: "
                                      f"{exc}") from exc
                if len(d):
                    tables[a.id] = d
        if not tables:
            raise ReportError(f"{run_dir}: no agent records (agent_<i>.csv or agents.npz) to replay")
        t0 = summary.get("t0_wall")
        self.t0_wall = float(t0) if t0 is not None else min(float(d.t_state[0]) for d in tables.values())
        self.series = {i: _series(self.sc, i, d, self.t0_wall) for i, d in tables.items()}
        self.t_range = (min(float(s.t[0]) for s in self.series.values()), max(float(s.t[-1]) for s in self.series.values()))
        self.versions = versions(self.sc, summary, self.t0_wall)
        self.has_start = t0 is not None

    # -- the page's side ----------------------------------------------------------------------------
    def hello(self, editable: bool) -> str:
        return hello(self.sc, self.mode, False, self.t_range, self.run_dir.name)

    def new_client(self) -> Playback:
        return Playback(self.t_range[0])

    def step(self, _dt: float) -> None:
        return None

    def advance(self, state: Playback, dt: float) -> Playback:
        return state.advance(dt, self.t_range)

    def control(self, state: Playback, msg: dict) -> tuple[Playback, bool]:
        return state.control(msg, self.t_range)

    def frame(self, seq: int, state: Playback) -> str:
        t = state.t
        p0 = self.sc.leader.trajectory.sample(t)[0]
        agents = []
        for aid, s in self.series.items():
            k = s.row_at(t)
            if k is None:
                continue
            agents.append(AgentView(
                id=aid, seq=k, t=float(s.t[k]), p=s.p[k], p_hat=s.p_hat[k], slot=s.offset + p0, form_m=float(s.form[k]),
                obs_m=float(s.obs[k]), mode=str(s.mode[k]), armed=bool(s.armed[k]), phase=str(s.phase[k]),
                loop_hz=float(s.loop_hz[k]), topology_version=self._runs(aid, t)).as_dict())
        return Frame(seq, t, t if self.has_start else None, p0, tuple(agents), state.playing).encode()

    def history(self, state: Playback) -> str:
        grid = np.arange(max(state.t - PLOT_WINDOW_S, self.t_range[0]), state.t, 1.0 / HISTORY_HZ)
        tracks = {}
        for aid, s in self.series.items():
            k = np.searchsorted(s.t, grid, side="right") - 1
            k = k[(k >= 0)]
            k = np.unique(k)
            if len(k):
                tracks[aid] = Track(s.t[k].tolist(), s.form[k].tolist(), s.obs[k].tolist(), s.p[k].tolist())
        return history(tracks)

    def _version_at(self, t: float) -> Version:
        current = self.versions[0]
        for v in self.versions:
            if v.t <= t:
                current = v
        return current

    def _runs(self, aid: int, t: float) -> int:
        runs = [v.version for v in self.versions if aid in v.acks and v.acks[aid] <= t]
        return max(runs) if runs else 0

    def status_at(self, t: float) -> TopologyStatus:
        v = self._version_at(t)
        alive = sorted(aid for aid, s in self.series.items() if s.row_at(t) is not None and s.t[0] <= t)
        lost = sorted(aid for aid, s in self.series.items() if t > s.t[-1] + GONE_S)
        applied = {aid: self._runs(aid, t) for aid in self.sc.ids if self._runs(aid, t)}
        latency = {aid: (ta - v.t) * 1000.0 for aid, ta in sorted(v.acks.items()) if ta <= t and np.isfinite(ta - v.t)}
        return TopologyStatus(v.doc, applied, latency, {"agent": alive, "vehicle": alive, "leader": [0]},
                              {"agent": lost, "vehicle": [], "leader": []}, v.doc.cut_off(),
                              v.doc.cut_off(alive=alive) if alive else v.doc.cut_off())

    def topology_message(self, state: Playback) -> str:
        v = self._version_at(state.t)
        notes = () if v.recorded else (f"the run did not record the graph of v{v.version}; the last recorded one is drawn",)
        return TopologyView(self.status_at(state.t), notes=notes).encode()

    async def run(self, changed: Callable[[], None]) -> None:
        return None  # each page's topology follows its own playback clock (sent with its frames)

    async def edit(self, edit: dict, force: bool) -> ProposalReply:
        raise WebRequestError("this is a replay of a finished run: nothing to change")

    async def command(self, name: str) -> None:
        raise WebRequestError("this is a replay of a finished run: no swarm to command")

    def close(self) -> None:
        return None
