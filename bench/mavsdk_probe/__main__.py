"""Does the simulated vehicle behave as PX4 v1.15/1.16 does for each MAVSDK call? A probe suite, plugin by plugin.

The runner. Starts one `python -m simvehicle` (the integration harness's `start_vehicle`, with a `run_dir`),
connects MAVSDK-Python 4.1 to it and runs the probes one at a time, each in a thread of its own: a probe that
raises, or outlives its timeout (at most 30 s), fails with the reason; after every probe the vehicle is brought
back to landed and disarmed (offboard stopped, LAND, disarm) for the next.

    python bench/mavsdk_probe [--only SUBSTRING] [--json PATH] [--list]

(`bench/` is no package, so the folder is run as a script; this module puts the repository and the harness's
folder on sys.path itself. `python -m bench.mavsdk_probe` from the repository root works too.)

Prints `PASS|FAIL  plugin.probe  detail` per probe (a FAIL adds what the vehicle logged meanwhile: refused commands,
its STATUSTEXTs, warnings), then `N of M probes behave as PX4`. Exit status 0 if all behaved, 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if not __package__:  # run as `python bench/mavsdk_probe`: sys.path[0] is this folder, and must be the repository
    sys.path[0] = str(ROOT)
elif str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(1, str(ROOT / "tests" / "integration" / "simvehicle"))

import simvehicle_harness as harness  # noqa: E402

from mavsdk import ComponentType, Configuration, Mavsdk, log_subscribe  # noqa: E402

from bench.mavsdk_probe import (action, info_telemetry, logs_ftp_direct, mission, mission_raw,  # noqa: E402
                                offboard, param)
from bench.mavsdk_probe.core import PROBES, Ctx, Fail, Probe, Result, err  # noqa: E402

# each group registers its probes when imported; they run group by group in this order, each group's in the order
# its module declares them
GROUPS = (info_telemetry, param, action, offboard, mission, mission_raw, logs_ftp_direct)


def in_run_order() -> list[Probe]:
    ordered = [p for g in GROUPS for p in PROBES if p.fn.__module__ == g.__name__]
    assert len(ordered) == len(PROBES), "a probe registered outside GROUPS"
    return ordered


_LOG_RE = re.compile(r"^\S+ \S+ (\w+) simvehicle\[\d+\] ([\w.]+): (.*)$")


def vehicle_log_since(vp: harness.VehicleProcess, offset_b: int) -> tuple[list[str], int]:
    """Lines the vehicle logged from byte `offset_b` on (pread: the child's file offset is left alone)."""
    fd = vp.log_file.fileno()
    size = os.fstat(fd).st_size
    data = os.pread(fd, max(0, size - offset_b), offset_b) if size > offset_b else b""
    return data.decode(errors="replace").splitlines(), size


def notable(lines: list[str], limit: int = 4) -> list[str]:
    """What the vehicle did that a FAIL line should show: refused commands, STATUSTEXTs, warnings, mission/log/ftp
    events (accepted routine commands left out)."""
    out: list[str] = []
    for line in lines:
        m = _LOG_RE.match(line)
        level, msg = (m.group(1), m.group(3)) if m else ("", line)
        keep = False
        if msg.startswith("command "):
            keep = not msg.endswith("MAV_RESULT_ACCEPTED")
            msg = re.sub(r"^command \d+ ", "", msg).replace("MAV_RESULT_", "")
        elif msg.startswith("STATUSTEXT: "):
            keep, msg = True, "STATUSTEXT '" + msg[len("STATUSTEXT: "):] + "'"
        elif level in ("WARNING", "ERROR") or any(w in msg for w in ("refused", "mission", "LOG_", "rejected")):
            keep = True
        if keep and msg not in out:
            out.append(msg)
    return out[-limit:]


def run_probe(ctx: Ctx, p: Probe, mavsdk_log: list[tuple[float, str, str]]) -> Result:
    c = ctx.for_probe()
    _, log0 = vehicle_log_since(ctx.vp, 1 << 62)
    sdk0 = len(mavsdk_log)
    box: dict = {}

    def target() -> None:
        try:
            box["detail"], box["ok"] = p.fn(c) or "ok", True
        except Fail as e:
            box["detail"], box["ok"] = str(e), False
        except Exception as e:  # noqa: BLE001  (a MAVSDK error is a refusal the vehicle gave)
            box["detail"], box["ok"] = err(e), False
    t0 = time.monotonic()
    th = threading.Thread(target=target, name=p.name, daemon=True)
    th.start()
    th.join(p.timeout)
    if th.is_alive():
        c.cancel.set()
        ok, detail = False, f"timed out after {p.timeout:g} s ({ctx.state()})"
    else:
        ok, detail = box["ok"], box["detail"]
    seconds = time.monotonic() - t0
    recovery = ctx.for_probe().recover()
    lines, _ = vehicle_log_since(ctx.vp, log0)
    sdk = [f"{lvl} {msg}" for _, lvl, msg in mavsdk_log[sdk0:] if lvl in ("WARN", "ERROR")]
    if not ok:
        said = notable(lines)
        detail += " | vehicle: " + ("; ".join(said) if said else "(nothing logged)")
    if (recovery and not ok) or "failed" in recovery:
        detail += f" | after: {recovery}"
    return Result(p.name, ok, detail, p.expect, round(seconds, 2), lines, sdk)


def connect(vp: harness.VehicleProcess, tmp: Path, mavsdk_log: list) -> Ctx:
    log_subscribe(lambda level, msg, _f, _l: (mavsdk_log.append((time.monotonic(), level.name, msg)), True)[1])
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{vp.gcs_port}")
    system = sdk.first_autopilot(15.0)
    if system is None:
        raise SystemExit(f"no autopilot heard on udp port {vp.gcs_port} within 15 s:\n{vp.output()[-2000:]}")
    ctx = Ctx(sdk, system, vp, tmp)
    c = ctx.for_probe()
    c.wait(lambda: math.isfinite(c.tel.home().latitude_deg) and c.tel.gps_info().num_satellites > 0, 15,
           "home position and GPS")
    ctx.home = ctx.tel.home()
    return ctx


def main() -> int:
    ap = argparse.ArgumentParser(prog="python bench/mavsdk_probe", description=__doc__.splitlines()[0])
    ap.add_argument("--only", metavar="SUBSTRING", help="run only the probes whose name contains this")
    ap.add_argument("--json", metavar="PATH", type=Path, help="write the results (and the logs of each) there")
    ap.add_argument("--list", action="store_true", help="list the probes and what PX4 does for each, run nothing")
    args = ap.parse_args()
    probes = [p for p in in_run_order() if not args.only or args.only in p.name]
    if args.list:
        for p in probes:
            print(f"{p.name:<44} {p.expect}")
        return 0
    if not probes:
        print(f"no probe matches {args.only!r}", file=sys.stderr)
        return 2
    t_start = time.monotonic()
    mavsdk_log: list[tuple[float, str, str]] = []
    results: list[Result] = []
    with tempfile.TemporaryDirectory(prefix="mavsdk_probe_") as td:
        tmp = Path(td)
        (tmp / "run").mkdir()
        vp = harness.start_vehicle(run_dir=tmp / "run")
        try:
            ctx = connect(vp, tmp, mavsdk_log)
            for p in probes:
                r = run_probe(ctx, p, mavsdk_log)
                results.append(r)
                print(f"{'PASS' if r.ok else 'FAIL'}  {r.name:<44} {r.detail}", flush=True)
        finally:
            vp.stop()
            vehicle_output = vp.output()
            vp.log_file.close()
    n_ok = sum(r.ok for r in results)
    elapsed = time.monotonic() - t_start
    print(f"{n_ok} of {len(results)} probes behave as PX4 ({elapsed:.0f} s)", flush=True)
    if args.json:
        args.json.write_text(json.dumps({
            "passed": n_ok, "total": len(results), "seconds": round(elapsed, 1),
            "probes": [vars(r) for r in results], "vehicle_output_tail": vehicle_output.splitlines()[-50:]},
            indent=1))
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if n_ok == len(results) else 1)  # skip MAVSDK's teardown of threads a timed-out probe may hold


if __name__ == "__main__":
    sys.exit(main())
