"""`simvehicle FILE (--id N | --ids 1-32) [--listen HOST] [--remote HOST] [--run-dir DIR] [--set key.path=value ...]`."""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import zenoh

from gcs.errors import SwarmlinkError
from gcs.lockstep import LockstepClock, clock_session_config, member_name
from gcs.runtime import StopFlag, die_with_parent, setup_logging, version_line
from gcs.scenario.flags import OneLineParser, log_level_flag, resolve_scenario, scenario_flag
from gcs.scenario.ids import id_list
from gcs.scenario.preflight import preflight

from .host import run

log = logging.getLogger("simvehicle")


def _parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="simvehicle", description="One PX4-like SITL quadrotor over MAVLink 2 / UDP.")
    p.add_argument("--version", action="version", version=version_line("simvehicle"))
    scenario_flag(p)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--id", type=int, help="agent id = the vehicle's MAVLink system id; PX4 instance = its position in the agents list")
    which.add_argument("--ids", type=id_list, help="several vehicles in this one process, e.g. 1-16 or 1,3,5-8: "
                       "each keeps its own sysid, ports, links and state machine; the physics is batched")
    p.add_argument("--listen", default=None, metavar="HOST",
                   help="the address its MAVLink links bind (mavlink.listen_host; default mavlink.host, 127.0.0.1): "
                        "0.0.0.0 for agents or ground stations on another machine")
    p.add_argument("--remote", default=None, metavar="HOST",
                   help="where its onboard link sends (mavlink.remote_host, as PX4's `mavlink start -t`; it also "
                        "answers whoever last spoke to it, e.g. an agent with udpout:THIS_HOST:14580)")
    p.add_argument("--run-dir", type=Path, default=None, metavar="DIR",
                   help="write each vehicle's flight log there, vehicle_<id>.ulg (PX4's ULog; default: none)")
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario key (value parsed as YAML); repeatable")
    log_level_flag(p)
    return p


def main(argv: list[str] | None = None) -> int:
    die_with_parent()
    args = _parser().parse_args(argv)
    ids = args.ids or (args.id,)
    setup_logging(getattr(args, "log_level", "INFO"), name=f"simvehicle[{args.id}]" if args.id is not None else
                  f"simvehicle[{ids[0]}..{ids[-1]}]")
    stop = StopFlag().install()
    try:
        resolve_scenario(args, "simvehicle")
        sets = [*args.set, *([f"mavlink.listen_host={args.listen}"] if args.listen else []),
                *([f"mavlink.remote_host={args.remote}"] if args.remote else [])]
        scenario = preflight(args.config, sets)
        if args.run_dir is not None:
            try:
                args.run_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                print(f"simvehicle: --run-dir {args.run_dir}: {exc.strerror or exc}", file=sys.stderr)
                return 2
        for i in ids:
            scenario.agent(i)  # each must exist: a ScenarioError names the unknown id
        if scenario.sim.lockstep:  # on the swarm's simulated clock, through the launcher's router
            with zenoh.open(clock_session_config(scenario.zenoh.connect)) as session:
                clock = LockstepClock(session, scenario.swarm_id, member_name("vehicle", ids), scenario.sim.epoch_s,
                                      stop.is_set)
                try:
                    clock.join()
                    run(scenario, ids, stop, clock, flight_log_dir=args.run_dir)
                finally:
                    clock.close()
        else:
            run(scenario, ids, stop, flight_log_dir=args.run_dir)
    except SwarmlinkError as exc:  # a bad scenario, a taken port, a missing signing key
        print(f"simvehicle: {exc}", file=sys.stderr)
        return exc.exit_code
    if stop.signal_name:
        log.info("stopped by %s", stop.signal_name)
    return 0
