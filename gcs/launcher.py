"""`gcs up`: a whole swarm from one scenario file, with a live status table and a run directory."""
from __future__ import annotations

import json
import logging
import shutil
import sys
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from .bus import keys
from .bus.agent_bus import LatestValue
from .bus.messages import AgentStatus, encode_json
from .bus.session import open_session, session_spec_for
from .report.summary import format_table, summarise
from .runtime import StopFlag
from .scenario.model import Scenario
from .supervisor import Supervisor, swarm_commands

log = logging.getLogger(__name__)

STATUS_PERIOD_S = 1.0
START_TIMEOUT_S = 30.0  # from launch until every agent is in OFFBOARD
SHUTDOWN_MARGIN_S = 5.0


def default_run_dir(scenario: Scenario) -> Path:
    return Path("runs") / f"{scenario.name}-{datetime.now().strftime('%Y%m%d-%H%M%S')}"


class Monitor:
    """Latest status of every agent, read from the bus (the launcher is an observer, not in the graph)."""

    def __init__(self, session, scenario: Scenario) -> None:
        self.sc = scenario
        self.subs = {a.id: LatestValue(session, keys.status(scenario.swarm_id, a.id), AgentStatus.decode)
                     for a in scenario.agents}

    def latest(self, now: float) -> dict[int, AgentStatus | None]:
        out = {}
        for i, sub in self.subs.items():
            f = sub.poll(now)
            out[i] = f.value if f is not None else None  # type: ignore[assignment]
        return out

    def table(self, statuses: dict[int, AgentStatus | None], t0: float | None, now_wall: float) -> str:
        t_rel = now_wall - t0 if t0 is not None else -1.0
        head = f"t={t_rel:6.1f}s  " if t0 is not None else "waiting for OFFBOARD  "
        rows = [head + f"{'id':>3} {'phase':>9} {'mode':>9} {'arm':>3} {'x':>7} {'y':>7} {'z':>6} {'form_m':>7} {'obs_m':>7} {'hz':>6}"]
        for i, st in statuses.items():
            if st is None or len(st.p) != 3:
                rows.append(" " * len(head) + f"{i:>3} {'(no status yet)':>30}")
                continue
            f = np.array(self.sc.agent(i).offset_m)
            p0 = self.sc.leader.trajectory.sample(st.t - t0 if t0 is not None else -1.0)[0]  # at the status time
            form = np.linalg.norm(np.array(st.p) - f - p0)
            obs = np.linalg.norm(np.array(st.p_hat) - f - p0)
            stale = f" stale:{st.stale_neighbours}" if st.stale_neighbours else ""
            rows.append(" " * len(head) + f"{i:>3} {st.phase:>9} {st.mode:>9} {('yes' if st.armed else 'no'):>3} "
                        f"{st.p[0]:7.2f} {st.p[1]:7.2f} {st.p[2]:6.2f} {form:7.3f} {obs:7.3f} {st.loop_hz:6.1f}{stale}")
        return "\n".join(rows)


def run_up(scenario: Scenario, config: str, overrides: tuple[str, ...], duration_s: float | None,
           run_dir: Path | None, stop: StopFlag, out=sys.stdout) -> int:
    duration = duration_s if duration_s is not None else scenario.duration_s
    run_dir = run_dir or default_run_dir(scenario)
    run_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(config, run_dir / "scenario.yaml")
    log.info("run directory %s", run_dir)
    t0: float | None = None
    crash: list[tuple[str, int]] = []
    with open_session(session_spec_for(scenario.zenoh, launcher=True)) as session, Supervisor(run_dir / "logs") as sup:
        monitor = Monitor(session, scenario)
        start_pub = session.declare_publisher(keys.start(scenario.swarm_id))
        try:
            for child in swarm_commands(config, overrides, scenario.n, run_dir):
                sup.start(child)
            launched = time.monotonic()
            next_status = launched
            while not stop.is_set():
                now = time.monotonic()
                crash = sup.crashed()
                if crash:
                    log.error("child exited unexpectedly: %s (logs in %s)", crash, run_dir / "logs")
                    break
                statuses = monitor.latest(now)
                if t0 is None:
                    if all(s is not None and s.phase == "flying" for s in statuses.values()):
                        t0 = time.time()
                        start_pub.put(encode_json({"t0": t0}))
                        log.info("every agent is in OFFBOARD: synchronised start")
                    elif now - launched > START_TIMEOUT_S:
                        log.error("not every agent reached OFFBOARD within %.0f s", START_TIMEOUT_S)
                        break
                elif time.time() - t0 >= duration:
                    break
                else:
                    start_pub.put(encode_json({"t0": t0}))  # late joiners (and lost samples) still learn t0
                if now >= next_status:
                    next_status += STATUS_PERIOD_S
                    out.write(monitor.table(statuses, t0, time.time()) + "\n\n")
                    out.flush()
                stop.wait(0.05)
            if stop.is_set():
                log.info("%s: landing the swarm", stop.signal_name)
            land_wait = scenario.control.land_timeout_s + SHUTDOWN_MARGIN_S
            sup.signal_role("agent")
            if not sup.wait_role("agent", land_wait):
                log.error("agents still running %.0f s after the landing request", land_wait)
            agent_codes = {n: c for n, c in sup.returncodes().items() if n.startswith("agent")}
        finally:
            sup.stop_all()
            start_pub.undeclare()
    summary = summarise(scenario, run_dir, t0, extra={"crashed": [n for n, _ in crash], "agent_exit_codes": agent_codes,
                                                      "duration_s": duration, "run_dir": str(run_dir)})
    out.write(format_table(summary) + "\n")
    out.write(f"run directory: {run_dir}\n")
    (run_dir / "meta.json").write_text(json.dumps({"t0_wall": t0, "config": config, "overrides": list(overrides)}))
    return 0 if summary["passed"] and not crash and not stop.is_set() else 1
