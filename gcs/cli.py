"""`gcs` command line: one table of subcommands, each a parser setup and a handler that calls a typed
run function. Every user-facing failure is a `SwarmlinkError` carrying its exit code (2: bad input,
nothing started; 1: a run that failed)."""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .agent.process import run_agents
from .bus.router import RouterSpec, run_router
from .errors import InputError, SwarmlinkError
from .launch_lockstep import check_lockstep, check_split, lockstep_overrides
from .launcher import Launch, run_up
from .portcheck import check_ports_free
from .leader import run_leader
from .links.relay import run_relay
from .report.cli_report import run_report
from .report.merge import ensure_summary, merge_runs
from .report.run_dirs import latest_run, prepare_run_dir
from .runtime import StopFlag, die_with_parent, setup_logging, version_line
from .scenario.flags import (OneLineParser, json_flag, link_flags, link_overrides, log_level_flag, resolve_scenario, scenario_flag,
                             seconds, set_flag, zenoh_flags)
from .sim.command import sim, sim_args, sweep, sweep_args
from .sim.cost_model import check_capacity
from .supervisor import Parts
from .topology.command import topology, topology_args
from .scenario.ids import id_list
from .scenario.model import ZENOH_DEFAULT_PORT
from .scenario.command import scenario, scenario_args
from .scenario.preflight import preflight
from .web.access import DEFAULT_FOXGLOVE_LISTEN, DEFAULT_LISTEN, WEB_TOKEN_ENV, parse_listen

log = logging.getLogger("gcs")


# -- the subcommands -------------------------------------------------------------------------------
def _up_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    p.add_argument("--duration", type=seconds, default=None, help="flight time after the synchronised start (s)")
    p.add_argument("--run-dir", type=Path, default=None, help="where to write data and summary.json")
    link_flags(p)
    p.add_argument("--instance", type=int, default=None, metavar="K",
                   help="swarm instance: move every port of the swarm (UDP and Zenoh) by K * 100, "
                        "so swarms run side by side (overrides the scenario's `instance`)")
    p.add_argument("--web", nargs="?", const=DEFAULT_LISTEN, default=None, metavar="HOST:PORT",
                   help=f"also serve the web view (default {DEFAULT_LISTEN}); its address is printed")
    p.add_argument("--foxglove", nargs="?", const=DEFAULT_FOXGLOVE_LISTEN, default=None, metavar="HOST:PORT",
                   help=f"also serve the swarm live over the Foxglove WebSocket protocol (default "
                        f"{DEFAULT_FOXGLOVE_LISTEN}), for Foxglove or Lichtblick")
    p.add_argument("--lockstep", action="store_true",
                   help="run every process on one simulated clock that advances when all have finished their "
                        "step (as fast as the steps allow: faster than real time for a small swarm, slower for a "
                        "large one; results independent of the machine's load)")
    p.add_argument("--force", action="store_true",
                   help="fly in real time even where the cost model says this machine cannot keep up")
    p.add_argument("--vehicles", choices=("simulated", "external"), default=None,
                   help="simulated: start a simvehicle per agent; external: fly the vehicles at the agents' "
                        "mavlink.connection (PX4 SITL, real PX4) and start none (overrides sim.vehicles)")
    p.add_argument("--only", default=None, metavar="PARTS",
                   help="run only this machine's part of the swarm: leader, agents=IDS, coordinator, e.g. "
                        "--only leader,agents=1-2 here and --only agents=3-4 there; the part with the leader "
                        "coordinates the start and the topology")
    zenoh_flags(p)
    set_flag(p)
    json_flag(p)


def _up(args: argparse.Namespace, stop: StopFlag) -> int:
    overrides = (*args.overrides, *link_overrides(args)) + (
        (f"instance={args.instance}",) if args.instance is not None else ()) + (
        ("sim.lockstep=true",) if args.lockstep else ()) + (
        (f"sim.vehicles={args.vehicles}",) if args.vehicles else ())
    scenario = preflight(args.config, overrides, every_role=True)
    parts = Parts.parse(args.only, scenario.ids) if args.only is not None else Parts()
    check_split(scenario, parts)
    if scenario.sim.lockstep:
        check_lockstep(scenario)
        overrides += lockstep_overrides(scenario)
        scenario = preflight(args.config, overrides, every_role=True)
    check_ports_free(scenario, parts)
    mine = len(parts.agent_ids(scenario.ids)) if not parts.whole else len(scenario.ids)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    estimate = check_capacity(scenario, mine, force=args.force, cores=cores)
    if estimate is not None:
        log.info("real time: %d agents need about %.1f of %d cores here (reference workload %.0f ms)", mine,
                 estimate.cores_needed, estimate.cores, estimate.reference_ms)
    web = parse_listen(args.web) if args.web is not None else None
    fox = parse_listen(args.foxglove) if args.foxglove is not None else None
    return run_up(Launch(scenario=scenario, config=args.config, overrides=overrides, duration_s=args.duration,
                         run_dir=args.run_dir, parts=parts, web=web, foxglove=fox, zenoh_mode=args.zenoh_mode,
                         zenoh_connect=tuple(args.zenoh_connect), json_summary=args.json),
                  stop, sys.stderr if args.json else sys.stdout)


def _start_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    p.add_argument("--duration", type=seconds, default=None, help="flight time after the synchronised start (s)")
    p.add_argument("--run-dir", type=Path, default=None,
                   help="where to write summary.json (the agents' --run-dir, to report on their records)")
    zenoh_flags(p)
    set_flag(p)
    json_flag(p)


def _start(args: argparse.Namespace, stop: StopFlag) -> int:
    config = args.config
    scenario = preflight(config, args.overrides, flies=False, zenoh_roles=("launcher",))
    parts = Parts(leader=False, agents=(), coordinator=True, whole=False)
    check_ports_free(scenario, parts)
    return run_up(Launch(scenario=scenario, config=config, overrides=tuple(args.overrides), duration_s=args.duration,
                         run_dir=args.run_dir, parts=parts, zenoh_mode=args.zenoh_mode,
                         zenoh_connect=tuple(args.zenoh_connect), json_summary=args.json),
                  stop, sys.stderr if args.json else sys.stdout)


def _agent_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--id", type=int, help="agent id (the vehicle's MAVLink system id)")
    which.add_argument("--ids", type=id_list, help="several agents in this process, e.g. 1-16 (SITL swarms: one "
                       "Zenoh session and one loop for all, each with its own link and subscriptions)")
    p.add_argument("--run-dir", type=Path, default=None, help="write agent_<id>.csv/json here")
    p.add_argument("--duration", type=seconds, default=None, help="land after this many seconds (default: until SIGTERM)")
    zenoh_flags(p)
    set_flag(p)


def _agent(args: argparse.Namespace, stop: StopFlag) -> int:
    scenario = preflight(args.config, args.overrides, **({} if args.ids else {
        "agent_id": args.id, "zenoh_roles": (f"agent{args.id}",)}))
    if args.run_dir is not None:  # a run gcs report reads, also when the agents were started by hand
        prepare_run_dir(args.run_dir, args.config, tuple(args.overrides))
    ids = args.ids or (args.id,)  # one agent is a host of one
    for i in ids:
        scenario.agent(i)  # a ScenarioError names an unknown id
    return run_agents(scenario, ids, args.run_dir, stop, args.duration, args.zenoh_mode, tuple(args.zenoh_connect))


def _leader_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    zenoh_flags(p)
    set_flag(p)


def _leader(args: argparse.Namespace, stop: StopFlag) -> int:
    scenario = preflight(args.config, args.overrides, flies=False, zenoh_roles=("leader",))
    return run_leader(scenario, stop, zenoh_mode=args.zenoh_mode, zenoh_connect=tuple(args.zenoh_connect))


def _web_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("target", nargs="?", type=Path, default=None, metavar="RUN_DIR|SCENARIO",
                   help="a finished run directory to replay (default: runs/latest), or a scenario file: attach to "
                        "its running swarm (over Zenoh)")
    p.add_argument("--config", default=None, help="attach to the running swarm of this scenario (over Zenoh)")
    p.add_argument("--listen", default=DEFAULT_LISTEN, metavar="HOST:PORT",
                   help=f"where to serve the page (default {DEFAULT_LISTEN}; elsewhere, edits need the printed token)")
    zenoh_flags(p)
    set_flag(p)


def _foxglove_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p)
    p.add_argument("--listen", default=DEFAULT_FOXGLOVE_LISTEN, metavar="HOST:PORT",
                   help=f"where to serve the Foxglove WebSocket (default {DEFAULT_FOXGLOVE_LISTEN}; port 0: any)")
    zenoh_flags(p)
    set_flag(p)


def _foxglove(args: argparse.Namespace, stop: StopFlag) -> int:
    listen = parse_listen(args.listen, allow_any_port=True)
    scenario = preflight(args.config, args.overrides, flies=False, zenoh_roles=("cli",))
    from .web.foxglove_live import run_foxglove_live  # foxglove-sdk's server is loaded only here

    return run_foxglove_live(scenario, listen.host, listen.port, stop, args.zenoh_mode, tuple(args.zenoh_connect))


def _web(args: argparse.Namespace, stop: StopFlag) -> int:
    args.run_dir = args.target if args.target is not None and args.target.is_dir() else None
    if args.target is not None and args.run_dir is None:
        if not args.target.is_file():
            raise InputError(f"{args.target}: no such run directory or scenario file")
        args.config = args.config or str(args.target)
    if args.run_dir is not None and args.config is not None:
        raise InputError("give either RUN_DIR (replay a finished run) or SCENARIO (attach to a running swarm)")
    if args.run_dir is None and args.config is None:
        args.run_dir = latest_run()
        if args.run_dir is None:
            raise InputError("no run to replay (runs/latest does not exist): give RUN_DIR, or SCENARIO to attach")
    listen = parse_listen(args.listen, os.environ.get(WEB_TOKEN_ENV))
    from .web.run import run_web_live, run_web_replay  # aiohttp is loaded only by the web view

    if args.run_dir is not None:
        return run_web_replay(args.run_dir, listen, stop)
    scenario = preflight(args.config, args.overrides, flies=False, zenoh_roles=("cli",))
    return run_web_live(scenario, listen, stop, args.zenoh_mode, tuple(args.zenoh_connect))


def _router_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p, "scenario YAML file (swarm id, agents, credentials)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="where to listen, e.g. tcp/0.0.0.0:7447 or tls/0.0.0.0:7447 (repeatable)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="other routers (repeatable)")
    p.add_argument("--acl", action="store_true",
                   help="access control by role: default deny; each role only its own keys; only cli proposes")
    p.add_argument("--users-file", default=None,
                   help="user:password lines that may log in (Zenoh dictionary_file); also this router's own login")
    p.add_argument("--name", default="router",
                   help="this router's login in the users file: router or router-<name> (default router)")
    p.add_argument("--tls-cert", default=None, help="this router's TLS certificate (PEM)")
    p.add_argument("--tls-key", default=None, help="this router's TLS private key (PEM)")
    p.add_argument("--mtls", action="store_true",
                   help="mutual TLS: require client certificates signed by zenoh.tls_root_ca (with --acl: CN = login)")
    set_flag(p)


def _router(args: argparse.Namespace, stop: StopFlag) -> int:
    scenario = preflight(args.config, args.overrides, flies=False)
    spec = RouterSpec(listen=tuple(args.listen) or (f"tcp/127.0.0.1:{ZENOH_DEFAULT_PORT}",), connect=tuple(args.connect),
                      acl=args.acl, users_file=args.users_file, tls_cert=args.tls_cert, tls_key=args.tls_key,
                      mtls=args.mtls, name=args.name)
    return run_router(scenario, spec, stop)


def _relay_args(p: argparse.ArgumentParser) -> None:
    scenario_flag(p, "scenario YAML file (its links: section)")
    p.add_argument("--run-dir", type=Path, default=None, help="write relay.json (counts per link) here")
    set_flag(p)


def _relay(args: argparse.Namespace, stop: StopFlag) -> int:
    scenario = preflight(args.config, args.overrides, zenoh_roles=("relay",))
    return run_relay(scenario, stop, args.run_dir)


def _report_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dirs", nargs="*", type=Path, metavar="RUN_DIR",
                   help="a run directory written by gcs sim, gcs up or the agents' --run-dir (default: runs/latest); "
                        "several: the parts of one run flown on several machines, merged into -o DIR")
    p.add_argument("-o", "--output", type=Path, default=None, help="where the merged run goes (with several RUN_DIRs)")
    json_flag(p)


def _report(args: argparse.Namespace, stop: StopFlag) -> int:
    dirs = args.run_dirs or [latest_run()]
    if dirs[0] is None:
        raise InputError("gcs report: no run yet (runs/latest does not exist): give a run directory")
    if len(dirs) > 1:
        if args.output is None:
            raise InputError(f"gcs report: {len(dirs)} run directories: name the merged run with -o DIR")
        run_dir = merge_runs(dirs, args.output)
    elif args.output is not None:
        raise InputError("gcs report: -o names the merge of several run directories; one is reported in place")
    else:
        run_dir = dirs[0]
    ensure_summary(run_dir)
    written = run_report(run_dir)
    if args.json:
        summary = json.loads((run_dir / "summary.json").read_text())
        print(json.dumps({**summary, "run_dir": str(run_dir), "report": [str(p) for p in written]}))
    else:
        print("\n".join(str(p) for p in written))
    return 0


# the examples at the end of each `gcs <command> --help`
EXAMPLES = {
    "up": """examples:
  gcs up configs/square4.yaml                            the paper's Section IV swarm, live
  gcs up configs/square4.yaml --delay-ms 50 --web        over 50 ms links, with the web view
  gcs up configs/px4-sitl4.yaml                          four PX4 SITL vehicles already running (docs/px4.md)
  gcs up swarm.yaml --only leader,agents=1-2             this machine's part of a swarm (docs/machines.md)""",
    "start": """examples:
  gcs start configs/square4.yaml --run-dir runs/hand     coordinate vehicles, agents and leader started by hand""",
    "agent": """examples:
  gcs agent configs/square4.yaml --id 1                  agent 1's controller (its vehicle: sysid 1)
  gcs agent configs/square4.yaml --ids 1-4 --run-dir runs/hand""",
    "topology": """examples:
  gcs topology show --config configs/square4.yaml
  gcs topology cut 2 3 --config configs/square4.yaml     agent 2 stops hearing agent 3""",
    "leader": """examples:
  gcs leader configs/square4.yaml""",
    "web": """examples:
  gcs web                                                replay the newest run (runs/latest)
  gcs web runs/square4-20261223-144305                   replay that run
  gcs web configs/square4.yaml                           attach to the running swarm of this scenario""",
    "router": """examples:
  gcs router configs/square4.yaml --listen tcp/0.0.0.0:7447""",
    "relay": """examples:
  gcs relay configs/square4.yaml --delay-ms 30            (gcs up starts it when links: asks for it)""",
    "sim": """examples:
  gcs sim configs/square4.yaml                           the same flight in one process, faster than real time
  gcs sim configs/ring16.yaml --delay-ms 100 --json      one JSON summary on stdout""",
    "scenario": """examples:
  gcs scenario new --agents 32 --shape circle -o configs/mine.yaml
  gcs scenario schema > scenario.schema.json""",
    "report": """examples:
  gcs report                                             the newest run (runs/latest)
  gcs report runs/part-a runs/part-b -o runs/merged      the parts of one run flown on two machines""",
    "sweep": """examples:
  gcs sweep configs/square4.yaml --set control.observer.k1=10,20,30""",
}


@dataclass(frozen=True)
class Subcommand:
    name: str
    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, StopFlag], int]


SUBCOMMANDS = (
    Subcommand("up", "start a whole swarm (vehicles, agents, leader) from one scenario", _up_args, _up),
    Subcommand("start", "coordinate a swarm started by hand (vehicles, agents, leader): its preflight gate, the "
               "order to arm, the synchronised start, the landing", _start_args, _start),
    Subcommand("agent", "run one agent's controller (observer + position TSMC)", _agent_args, _agent),
    Subcommand("topology", "show or change the communication graph of a running swarm", topology_args, topology),
    Subcommand("leader", "publish the virtual leader's trajectory", _leader_args, _leader),
    Subcommand("web", "the formation, its errors and the graph in a browser: a running swarm, or a run replayed",
               _web_args, _web),
    Subcommand("foxglove", "a running swarm live in Foxglove or Lichtblick (Foxglove WebSocket); runs: run.mcap",
               _foxglove_args, _foxglove),
    Subcommand("router", "run a Zenoh router (for swarms across machines)", _router_args, _router),
    Subcommand("relay", "emulate the scenario's MAVLink links between vehicles and agents (gcs up starts it)",
               _relay_args, _relay),
    Subcommand("sim", "run the scenario in one process, faster than real time (no network)", sim_args, sim),
    Subcommand("scenario", "generate scenarios (gcs scenario new --agents 32 --shape circle ...), their reference and "
               "JSON Schema", scenario_args, scenario),
    Subcommand("report", "figures like the paper's (Figs. 2-4), observer and loop timing, into RUN_DIR/report/",
               _report_args, _report),
    Subcommand("sweep", "gcs sim over a grid of scenario overrides; one table of metrics per grid point",
               sweep_args, sweep),
)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="gcs", description="Swarmlink ground side: formation controllers over MAVLink and Zenoh")
    parser.add_argument("--version", action="version", version=version_line("gcs"))
    sub = parser.add_subparsers(dest="cmd", required=True)
    for cmd in SUBCOMMANDS:
        p = sub.add_parser(cmd.name, help=cmd.help, epilog=EXAMPLES.get(cmd.name),
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        cmd.arguments(p)
        p.set_defaults(handler=cmd.run)
    log_level_flag(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    ids = getattr(args, "ids", None)
    setup_logging(getattr(args, "log_level", "INFO"), args.cmd + (f"-{args.id}" if getattr(args, "id", None) else
                                              f"s-{ids[0]}-{ids[-1]}" if ids else ""))
    die_with_parent()
    stop = StopFlag().install()
    try:
        if hasattr(args, "config_option"):
            resolve_scenario(args, f"gcs {args.cmd}")
        return args.handler(args, stop)
    except SwarmlinkError as exc:
        command = " ".join([args.cmd] + [v for a in ("scenario_cmd", "topo_cmd") if (v := getattr(args, a, None))])
        print(f"gcs {command}: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
