"""The log_files, ftp and mavlink_direct probes: the ULog an arm/disarm leaves (listed, downloaded, read by pyulog),
PX4's MAVLink FTP (the root listing, the virtual @PARAM file), and raw messages and commands through
MavlinkDirect."""
from __future__ import annotations

import json
import struct
import threading
import time

from mavsdk.plugins.ftp import FtpResult
from mavsdk.plugins.log_files import LogFilesResult
from mavsdk.plugins.mavlink_direct import MavlinkMessage

from .core import Ctx, Fail, name_of, probe


def _log_entries(c: Ctx):
    c.arm()  # PX4 logs from arming to disarming (SDLOG_MODE 0): one arm/disarm leaves a log
    c.sleep(1.0)
    c.action.disarm()
    c.wait(lambda: not c.tel.armed(), 3, "disarm")
    c.sleep(1.0)
    return c.logs.get_entries()


@probe("log_files.get_entries", timeout=20)
def _(c: Ctx):
    """log_files.get_entries() after an arm/disarm: at least one ULog, with a date and a size."""
    entries = _log_entries(c)
    c.check(entries and all(e.size_bytes > 0 for e in entries), f"{len(entries)} entries")
    return f"{len(entries)} log(s), last {entries[-1].size_bytes} B, {entries[-1].date}"


@probe("log_files.download_log_file", timeout=30)
def _(c: Ctx):
    """log_files.download_log_file(the last log) to a temporary file: SUCCESS, all bytes, and pyulog.ULog reads it
    (vehicle_status, vehicle_local_position among its topics)."""
    from pyulog import ULog
    entries = _log_entries(c)
    c.check(entries, "no log entries")
    e = entries[-1]
    path = c.tmp / f"log_{e.id}.ulg"
    done, box = threading.Event(), {}

    def cb(result, progress, _ud):
        if result == LogFilesResult.NEXT:
            box["progress"] = progress.progress
        else:
            box["result"] = result
            done.set()
    t0 = time.monotonic()
    c.logs.download_log_file_async(e, str(path), cb)
    if not done.wait(22):
        c.logs.cancel_download_log_file()
        raise Fail(f"download not finished in 22 s (progress {box.get('progress', 0):.0%})")
    c.check(box["result"] == LogFilesResult.SUCCESS, f"download -> {name_of(box['result'])}")
    size = path.stat().st_size
    c.check(size == e.size_bytes, f"{size} B written, entry says {e.size_bytes}")
    ulog = ULog(str(path))
    topics = sorted({d.name for d in ulog.data_list})
    c.check({"vehicle_status", "vehicle_local_position"} <= set(topics), f"topics {topics}")
    return f"{size} B in {time.monotonic() - t0:.1f} s, {len(topics)} topics"


@probe("ftp.list_directory")
def _(c: Ctx):
    """ftp.list_directory('/'): PX4 lists the files and directories of its root file system (MAVLink FTP
    ListDirectory); virtual '@' entries such as @PARAM are not among them."""
    d = c.ftp.list_directory("/")
    names = [getattr(e, "name", str(e)) for e in d.entries]
    c.check([n for n in names if not n.startswith("@")], f"lists only {names or 'nothing'}")
    return f"{len(names)} entries: {', '.join(names[:5])}"


@probe("ftp.download_param_file")
def _(c: Ctx):
    """ftp.download('@PARAM/param.pck'): PX4's virtual parameter file (what QGC fetches first), packed format."""
    out = c.tmp / "ftp"
    out.mkdir(exist_ok=True)
    done, box = threading.Event(), {}

    def cb(result, progress, _ud):
        if result != FtpResult.NEXT:
            box["result"] = result
            done.set()
    c.ftp.download_async("@PARAM/param.pck", str(out), False, cb)
    c.check(done.wait(8), "download not finished in 8 s")
    c.check(box["result"] == FtpResult.SUCCESS, f"download -> {name_of(box['result'])}")
    data = (out / "param.pck").read_bytes()
    magic, count = struct.unpack_from("<HH", data)
    c.check(magic in (0x671B, 0x671C) and count > 0, f"magic {magic:#x}, {count} params")
    return f"{len(data)} B, {count} parameters"


@probe("mavlink_direct.subscribe_heartbeat")
def _(c: Ctx):
    """mavlink_direct.subscribe_message('HEARTBEAT'): PX4's 1 Hz heartbeat from 1/1, autopilot PX4 (12), quadrotor."""
    got = []
    h = c.direct.subscribe_message("HEARTBEAT", lambda m, _ud: got.append(m))
    try:
        c.wait(lambda: [m for m in got if m.system_id == 1], 3, "HEARTBEAT from system 1")
    finally:
        c.direct.unsubscribe_message(h)
    m = next(m for m in got if m.system_id == 1)
    f = json.loads(m.fields_json)
    c.check(m.component_id == 1 and f.get("autopilot") == 12 and f.get("type") == 2, f"{m}")
    return f"autopilot {f['autopilot']}, type {f['type']}, custom_mode {f.get('custom_mode')}"


@probe("mavlink_direct.send_command")
def _(c: Ctx):
    """mavlink_direct.send_command(COMMAND_LONG REQUEST_MESSAGE AUTOPILOT_VERSION): ack result 0 (ACCEPTED) and the
    AUTOPILOT_VERSION follows."""
    got = []
    h = c.direct.subscribe_message("AUTOPILOT_VERSION", lambda m, _ud: got.append(m))
    try:
        fields = {"target_system": 1, "target_component": 1, "command": 512, "confirmation": 0, "param1": 148,
                  "param2": 0, "param3": 0, "param4": 0, "param5": 0, "param6": 0, "param7": 0}
        ack = c.direct.send_command(MavlinkMessage("COMMAND_LONG", 0, 0, 1, 1, json.dumps(fields)))
        result = json.loads(ack.fields_json).get("result")
        c.check(result == 0, f"ack result {result}")
        c.wait(lambda: got, 3, "AUTOPILOT_VERSION")
    finally:
        c.direct.unsubscribe_message(h)
    return "ACCEPTED, AUTOPILOT_VERSION received"


@probe("mavlink_direct.send_message")
def _(c: Ctx):
    """mavlink_direct.send_message(PARAM_REQUEST_READ 'MPC_XY_CRUISE'): PX4 answers PARAM_VALUE 5.0 (REAL32)."""
    got = []
    h = c.direct.subscribe_message("PARAM_VALUE", lambda m, _ud: got.append(m))
    try:
        fields = {"target_system": 1, "target_component": 1, "param_id": "MPC_XY_CRUISE", "param_index": -1}
        c.direct.send_message(MavlinkMessage("PARAM_REQUEST_READ", 0, 0, 1, 1, json.dumps(fields)))

        def answer():
            for m in got:
                f = json.loads(m.fields_json)
                if str(f.get("param_id", "")).rstrip("\x00") == "MPC_XY_CRUISE":
                    return f
            return None
        f = c.wait(answer, 3, "PARAM_VALUE for MPC_XY_CRUISE")
    finally:
        c.direct.unsubscribe_message(h)
    c.check(abs(float(f["param_value"]) - 5.0) < 1e-6 and f.get("param_type") == 9, f"{f}")
    return f"PARAM_VALUE {f['param_value']} (type {f['param_type']})"
