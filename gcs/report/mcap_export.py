"""`run.mcap`: a run directory (of `gcs up` or `gcs sim`, the same code for both) as one MCAP file that Foxglove
and Lichtblick open with no setup (`foxglove_channels`), written through foxglove-sdk's MCAP writer.

What it holds, at MCAP_RATE_HZ (less for a large swarm, `mcap_rate_hz`): each agent's pose, its observer estimate, its slot and its state (from its
records); the vehicles' true poses where their flight logs are there (`vehicle_<id>.ulg`, read with pyulog, or as
`gcs sim` logged them);
the leader; the scene with the graph; every topology version at the time it took effect; the link statistics."""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Mapping

import foxglove
import numpy as np

from gcs.control.frames import euler_to_quat
from gcs.control.graph import Graph
from gcs.mavlink.flight_log import LoggedPose, flight_log_path
from gcs.scenario.model import Scenario
from gcs.scenario.topology import scheduled_documents

from .foxglove_channels import AgentSample, GraphView, SwarmChannels
from .run_data import AgentSeries, ReportError, RunData, leader_path, load_run, load_scenario_of_run
from .true_poses import TruePoses

log = logging.getLogger(__name__)

MCAP_FILE = "run.mcap"
MCAP_RATE_HZ = 20.0  # the agents' channels, up to MCAP_SWARM_SAMPLES_PER_S / N for a large swarm
MCAP_SWARM_SAMPLES_PER_S = 1000.0  # agent samples per second of flight (bounds the cost at any N)
MCAP_MIN_RATE_HZ = 1.0
SCENE_EVERY = 4  # the scene at every fourth of those instants


def mcap_rate_hz(n_agents: int) -> float:
    return min(MCAP_RATE_HZ, max(MCAP_MIN_RATE_HZ, MCAP_SWARM_SAMPLES_PER_S / max(n_agents, 1)))


def topology_timeline(scenario: Scenario, summary: dict, t0_wall: float) -> list[tuple[float, GraphView]]:
    """Every topology version with the time (s since t0) it was published: `gcs up` records them in its
    summary; `gcs sim` applies the scenario's schedule."""
    changes = (summary.get("topology") or {}).get("changes")
    if changes:
        out = []
        for c in changes:
            doc = c.get("doc") or {}
            out.append((float(c.get("published_wall", t0_wall)) - t0_wall, GraphView.of(int(c["version"]), Graph(
                np.asarray(doc.get("W"), dtype=float), np.asarray(doc.get("B"), dtype=float),
                tuple(doc.get("ids", scenario.ids))))))
        return sorted(out, key=lambda tv: tv[0])
    g = scenario.topology
    return [(-np.inf, GraphView.of(1, g))] + [
        (t, GraphView.of(doc.version, doc.graph))
        for t, doc in scheduled_documents(scenario)]


def _sample(a: AgentSeries, t: float, true: TruePoses | None) -> AgentSample | None:
    k = int(np.searchsorted(a.t_s, t, side="right")) - 1
    if k < 0:
        return None
    slot = a.p0[k] + a.offset_m
    pose = true.at(t) if true is not None else None
    p, q = pose if pose is not None else (a.p[k], euler_to_quat(a.eta[k]))
    return AgentSample(agent_id=a.id, p=p, q_wxyz=q, p_hat=a.p_hat[k], slot=slot, eta=a.eta[k], eta_d=a.eta_d[k],
                       engaged=bool(a.engaged[k]))


def write_run_mcap(run_dir: Path, run: RunData | None = None, *,
                   logged_poses: Mapping[int, LoggedPose] | None = None) -> Path:
    """Write `run_dir/run.mcap` (replacing one already there); returns its path. The vehicles' true poses are
    their flight logs': `logged_poses` where the caller has them (`gcs sim` wrote the logs from memory: the same
    values as reading each file back, without reading 10,000 files), else read from each file there is."""
    run_dir = Path(run_dir)
    run = run or load_run(run_dir)
    scenario = load_scenario_of_run(run_dir)
    t0 = run.t0_wall
    true = {}
    for a in run.agents:
        spawn, path = np.asarray(scenario.agent(a.id).spawn_m, float), flight_log_path(run_dir, a.id)
        if logged_poses is not None and a.id in logged_poses:
            true[a.id] = TruePoses.of_log(logged_poses[a.id], spawn, t0)
        elif path.exists():
            true[a.id] = TruePoses.read(path, spawn, t0)
    timeline = topology_timeline(scenario, run.summary, t0)
    t_end = max((float(a.t_s[-1]) for a in run.agents), default=0.0)
    t_start = min((float(a.t_s[0]) for a in run.agents), default=0.0)
    times = np.arange(t_start, t_end + 1e-9, 1.0 / mcap_rate_hz(len(run.agents)))
    path = run_dir / MCAP_FILE
    context = foxglove.Context()
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=context)
    channels = SwarmChannels([a.id for a in run.agents], context)
    try:
        version, graph = None, timeline[0][1]
        leader = leader_path(scenario, times)
        for k, (t, p0) in enumerate(zip(times, leader)):
            t_ns = int(round((t0 + t) * 1e9))
            for t_v, g in timeline:
                if t_v <= t:
                    graph = g
            if graph.version != version:
                version = graph.version
                channels.topology(t_ns, graph)
            samples = [s for a in run.agents if (s := _sample(a, float(t), true.get(a.id))) is not None]
            channels.agents(t_ns, samples, p0)
            if k % SCENE_EVERY == 0:
                channels.scene(t_ns, samples, p0, graph)
        channels.links(int(round((t0 + t_end) * 1e9)), run.summary.get("link_stats") or {})
    finally:
        channels.close()
        writer.close()
    return path


def export_run_mcap(run_dir: Path, *, logged_poses: Mapping[int, LoggedPose] | None = None) -> Path | None:
    """`write_run_mcap` at the end of a run: a failure costs the MCAP file, never the run, and is said in one
    line."""
    try:
        return write_run_mcap(run_dir, logged_poses=logged_poses)
    except ReportError as exc:
        log.warning("%s: no %s written: %s", run_dir, MCAP_FILE, exc)
    except Exception:  # noqa: BLE001 (an export after the flight never fails the run: said with its traceback)
        log.exception("%s: no %s written", run_dir, MCAP_FILE)
    return None
