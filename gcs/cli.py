"""`gcs` command line: thin parsing that calls typed run functions."""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .runtime import StopFlag, die_with_parent, setup_logging
from .scenario import ScenarioError, load_scenario
from .scenario.loader import check_flyable

log = logging.getLogger("gcs")

EXIT_BAD_INPUT = 2


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario value, e.g. --set control.observer.k1=20 (repeatable)")
    p.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING, ERROR (default INFO)")


def _zenoh_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--zenoh-mode", choices=("peer", "client"), default=None, help="override zenoh.mode")
    p.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                   help="a Zenoh router or peer to connect to, e.g. tcp/10.0.0.2:7447 (repeatable)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gcs", description="Swarmlink ground side: formation controllers over MAVLink and Zenoh")
    sub = parser.add_subparsers(dest="cmd", required=True)

    up = sub.add_parser("up", help="start a whole swarm (vehicles, agents, leader) from one scenario")
    up.add_argument("config", help="scenario YAML file")
    up.add_argument("--duration", type=float, default=None, help="flight time after the synchronised start (s)")
    up.add_argument("--run-dir", type=Path, default=None, help="where to write data and summary.json")
    _common(up)

    agent = sub.add_parser("agent", help="run one agent's controller (observer + position TSMC)")
    agent.add_argument("--config", required=True, help="scenario YAML file")
    agent.add_argument("--id", type=int, required=True, help="agent id (1-based)")
    agent.add_argument("--run-dir", type=Path, default=None, help="write agent_<id>.csv/json here")
    agent.add_argument("--duration", type=float, default=None, help="land after this many seconds (default: until SIGTERM)")
    _zenoh_flags(agent)
    _common(agent)

    topo = sub.add_parser("topology", help="show or change the communication graph of a running swarm")
    tsub = topo.add_subparsers(dest="topo_cmd", required=True)
    t_show = tsub.add_parser("show", help="the current graph, its version, who applied it, who can reach the leader")
    t_apply = tsub.add_parser("apply", help="publish a topology file (W, B, observer_gains, or leader/cut/link edits)")
    t_apply.add_argument("file", type=Path, help="topology YAML")
    t_set = tsub.add_parser("set", help="set which agents hear the leader")
    t_set.add_argument("--leader", required=True, help="agent id(s) pinned to the leader, comma separated")
    t_cut = tsub.add_parser("cut", help="agent I stops hearing agent J")
    t_link = tsub.add_parser("link", help="agent I hears agent J")
    for p in (t_cut, t_link):
        p.add_argument("receiver", type=int, help="agent I (the one that listens)")
        p.add_argument("sender", type=int, help="agent J (the one it hears)")
    t_link.add_argument("--weight", type=float, default=1.0, help="w_ij (default 1)")
    for p in (t_show, t_apply, t_set, t_cut, t_link):
        p.add_argument("--config", default=None, help="the running swarm's scenario (a topology file may name it with `scenario:`)")
        if p is not t_show:
            p.add_argument("--force", action="store_true", help="publish even without a spanning tree from the leader")
            p.add_argument("--timeout", type=float, default=2.0, help="how long to wait for the agents' acknowledgements (s)")
        _common(p)

    leader = sub.add_parser("leader", help="publish the virtual leader's trajectory")
    leader.add_argument("--config", required=True, help="scenario YAML file")
    _zenoh_flags(leader)
    _common(leader)

    router = sub.add_parser("router", help="run a Zenoh router (for swarms across machines)")
    router.add_argument("--config", required=True, help="scenario YAML file (swarm id, agents, credentials)")
    router.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                        help="where to listen, e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7447 (repeatable)")
    router.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="other routers (repeatable)")
    router.add_argument("--acl", action="store_true", help="enforce: each agent may publish only its own keys")
    router.add_argument("--users-file", default=None, help="user:password lines that may log in (Zenoh dictionary_file)")
    router.add_argument("--tls-cert", default=None, help="this router's TLS certificate (PEM)")
    router.add_argument("--tls-key", default=None, help="this router's TLS private key (PEM)")
    _common(router)
    sim = sub.add_parser("sim", help="run the scenario in one process, faster than real time (no network)")
    sim.add_argument("config", help="scenario YAML file")
    sim.add_argument("--duration", type=float, default=None, help="simulated flight time (s)")
    sim.add_argument("--run-dir", type=Path, default=None, help="where to write data and summary.json")
    sim.add_argument("--delay-ms", type=float, default=0.0, help="modelled setpoint delay (ms)")
    sim.add_argument("--loss", type=float, default=0.0, help="modelled message loss probability (0..1)")
    sim.add_argument("--seed", type=int, default=0, help="random seed for the link model")
    _common(sim)
    report = sub.add_parser("report", help="figures like the paper's (Figs. 2-4), observer and loop timing, into RUN_DIR/report/")
    report.add_argument("run_dir", type=Path, help="a run directory written by gcs sim or gcs up")
    report.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING, ERROR (default INFO)")
    sweep = sub.add_parser("sweep", help="gcs sim over a grid of scenario overrides; one table of metrics per grid point")
    sweep.add_argument("config", help="scenario YAML file")
    sweep.add_argument("--set", dest="grid", action="append", default=[], metavar="KEY=V1,V2,...",
                       help="one grid axis, e.g. --set control.observer.k1=10,20,30 (repeatable: cartesian product)")
    sweep.add_argument("--duration", type=float, default=None, help="simulated flight time of each point (s)")
    sweep.add_argument("--run-dir", type=Path, default=None, help="sweep directory: one subdirectory per point, sweep.csv/json")
    sweep.add_argument("--delay-ms", type=float, default=0.0, help="modelled setpoint delay (ms)")
    sweep.add_argument("--loss", type=float, default=0.0, help="modelled message loss probability (0..1)")
    sweep.add_argument("--seed", type=int, default=0, help="random seed for the link model")
    sweep.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING, ERROR (default INFO)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    name = f"{args.cmd}" + (f"-{args.id}" if getattr(args, "id", None) else "")
    setup_logging(args.log_level, name)
    die_with_parent()
    if args.cmd in ("report", "sweep"):
        return _report(args) if args.cmd == "report" else _sweep(args)
    config = getattr(args, "config")
    if args.cmd == "topology" and config is None:
        from .topology.cli import scenario_named_by
        from .topology.document import TopologyError

        try:
            named = scenario_named_by(args.file) if args.topo_cmd == "apply" else None
        except TopologyError as exc:
            print(f"gcs: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        if named is None:
            print("gcs topology: give --config SCENARIO (the running swarm's scenario file)", file=sys.stderr)
            return EXIT_BAD_INPUT
        config = str(named)
    try:
        scenario = load_scenario(config, args.overrides)
        if args.cmd in ("up", "agent", "leader"):
            from .bus.security import SecurityError, login_settings

            for role in ("launcher", "leader", "cli") + tuple(f"agent{a.id}" for a in scenario.agents):
                try:
                    login_settings(scenario.zenoh.credentials_file, role)
                except SecurityError as exc:
                    print(f"gcs: {config}: zenoh.credentials_file: {exc}", file=sys.stderr)
                    return EXIT_BAD_INPUT
        if args.cmd in ("up", "agent"):
            check_flyable(scenario)
            if scenario.mavlink.signing.enabled:
                from .mavlink.signing import SigningError, load_key

                try:
                    load_key(scenario.mavlink.signing)
                except SigningError as exc:
                    print(f"gcs: {config}: mavlink.signing: {exc}", file=sys.stderr)
                    return EXIT_BAD_INPUT
        if getattr(args, "id", None) is not None:
            scenario.agent(args.id)
    except (ScenarioError, KeyError) as exc:
        print(f"gcs: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    stop = StopFlag().install()
    if args.cmd == "up":
        from .launcher import run_up

        return run_up(scenario, config, tuple(args.overrides), args.duration, args.run_dir, stop)
    if args.cmd == "agent":
        from .agent.loop import AgentError, run_agent
        from .mavlink.signing import SigningError
        from .mavlink.transport import TransportError

        try:
            return run_agent(scenario, args.id, args.run_dir, stop, args.duration, args.zenoh_mode,
                             tuple(args.zenoh_connect))
        except (AgentError, SigningError, TransportError) as exc:
            log.error("%s", exc)
            return 1
        except OSError as exc:
            log.error("%s", exc)
            return 1
    if args.cmd == "sim":
        from .launcher import default_run_dir
        from .report.summary import format_table
        from .sim.engine import LinkModel
        from .sim.run import run_sim

        try:
            link = LinkModel(delay_s=args.delay_ms / 1000.0, loss=args.loss, seed=args.seed)
        except ValueError as exc:
            print(f"gcs sim: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
        run_dir = args.run_dir or default_run_dir(scenario)
        summary = run_sim(scenario, args.duration or scenario.duration_s, run_dir, link, config, tuple(args.overrides))
        print(format_table(summary))
        print(f"run directory: {run_dir}")
        return 0 if summary["passed"] else 1
    if args.cmd == "topology":
        return _topology(args, scenario)
    if args.cmd == "leader":
        from .leader import run_leader

        return run_leader(scenario, stop, zenoh_mode=args.zenoh_mode, zenoh_connect=tuple(args.zenoh_connect))
    if args.cmd == "router":
        from .bus.router import RouterSpec, run_router
        from .scenario.model import ZENOH_DEFAULT_PORT
        from .bus.security import SecurityError

        try:
            return run_router(scenario, RouterSpec(listen=tuple(args.listen) or (f"tcp/127.0.0.1:{ZENOH_DEFAULT_PORT}",),
                                                   connect=tuple(args.connect), acl=args.acl, users_file=args.users_file,
                                                   tls_cert=args.tls_cert, tls_key=args.tls_key), stop)
        except SecurityError as exc:
            print(f"gcs router: {exc}", file=sys.stderr)
            return EXIT_BAD_INPUT
    return EXIT_BAD_INPUT


def _topology(args: argparse.Namespace, scenario) -> int:
    from .topology.cli import SwarmUnreachable, load_edit_file, propose, show
    from .topology.document import TopologyError

    try:
        if args.topo_cmd == "show":
            return show(scenario)
        if args.topo_cmd == "apply":
            edit = {k: v for k, v in load_edit_file(args.file).items() if k != "scenario"}
        elif args.topo_cmd == "set":
            try:
                edit = {"leader": [int(x) for x in args.leader.split(",")]}
            except ValueError:
                print(f"gcs topology set: --leader expects agent ids like 3 or 1,3, got {args.leader!r}", file=sys.stderr)
                return EXIT_BAD_INPUT
        elif args.topo_cmd == "cut":
            edit = {"cut": [[args.receiver, args.sender]]}
        else:
            edit = {"link": [[args.receiver, args.sender, args.weight]]}
        return propose(scenario, edit, args.force, args.timeout)
    except (TopologyError, SwarmUnreachable) as exc:
        print(f"gcs topology: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT if isinstance(exc, TopologyError) else 1


def _report(args: argparse.Namespace) -> int:
    from .report.cli_report import ReportError, run_report

    try:
        paths = run_report(args.run_dir)
    except ReportError as exc:
        print(f"gcs report: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print("\n".join(str(p) for p in paths))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .launcher import default_run_dir
    from .sim.engine import LinkModel
    from .sim.sweep import SweepError, format_sweep_table, plan_sweep, run_sweep

    try:
        link = LinkModel(delay_s=args.delay_ms / 1000.0, loss=args.loss, seed=args.seed)
        default_dir = default_run_dir(load_scenario(args.config))
        run_dir = args.run_dir or default_dir.with_name(f"{default_dir.name}-sweep")
        plan = plan_sweep(args.config, args.grid, args.duration, run_dir)
    except (ScenarioError, SweepError, ValueError) as exc:
        print(f"gcs sweep: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    rows = run_sweep(plan, link)
    print(format_sweep_table(plan.axes, rows))
    print(f"sweep directory: {plan.run_dir}")
    return 0 if any(r.passed for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
