"""`simvehicle --config FILE --id N [--set key.path=value ...] [--log-level INFO]`."""
from __future__ import annotations

import argparse
import logging
import sys

from gcs.errors import SwarmlinkError
from gcs.runtime import StopFlag, die_with_parent, setup_logging
from gcs.scenario.preflight import preflight

from .vehicle import run

log = logging.getLogger("simvehicle")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="simvehicle", description="One PX4-like SITL quadrotor over MAVLink 2 / UDP.")
    p.add_argument("--config", required=True, help="scenario YAML file")
    p.add_argument("--id", type=int, required=True, help="agent id = the vehicle's MAVLink system id; PX4 instance = its position in the agents list")
    p.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE",
                   help="override a scenario key (value parsed as YAML); repeatable")
    p.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    return p


def main(argv: list[str] | None = None) -> int:
    die_with_parent()
    args = _parser().parse_args(argv)
    setup_logging(args.log_level, name=f"simvehicle[{args.id}]")
    stop = StopFlag().install()
    try:
        scenario = preflight(args.config, args.set, agent_id=args.id)
        run(scenario, args.id, stop)
    except SwarmlinkError as exc:  # a bad scenario, a taken port, a missing signing key
        print(f"simvehicle: {exc}", file=sys.stderr)
        return exc.exit_code
    if stop.signal_name:
        log.info("stopped by %s", stop.signal_name)
    return 0
