"""A vehicle's ULog from a real `simvehicle` process: a vehicle killed with SIGKILL leaves a log PX4's tools open,
up to the moment it was killed."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from .conftest import ROOT, scenario_copy, wait_for

pytestmark = pytest.mark.integration
pyulog = pytest.importorskip("pyulog")


def test_a_vehicle_killed_mid_flight_leaves_a_readable_ulog(tmp_path):
    cfg = scenario_copy(tmp_path)
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "simvehicle", str(cfg), "--id", "2", "--run-dir", str(run)],
                         cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        log_path = run / "vehicle_2.ulg"
        assert wait_for(lambda: log_path.exists() and log_path.stat().st_size > 0, 20)
        started = time.monotonic()
        time.sleep(2.0)
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
        lived_s = time.monotonic() - started
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == -signal.SIGKILL
    log = pyulog.ULog(str(log_path))
    lp = log.get_dataset("vehicle_local_position").data
    # 10 Hz up to at most 0.1 s (the flush interval) before the kill
    assert 10 * (lived_s - 0.3) <= len(lp["x"]) <= 10 * (lived_s + 1.5), (len(lp["x"]), lived_s)
    assert log.msg_info_dict["sys_name"] == "PX4" and log.initial_parameters["MAV_SYS_ID"] == 2
