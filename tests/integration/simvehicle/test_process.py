"""The vehicle as a real process: closed-loop hover, clean exit on signals, bad configuration."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from simvehicle_harness import CONFIG, ROOT, MavClient, VehicleProcess, start_vehicle
from gcs.mavlink.px4 import Px4Mode, mavlink2

pytestmark = pytest.mark.integration


def test_closed_loop_level_attitude_and_hover_thrust_holds_altitude(gcs: MavClient) -> None:
    """A small client: level attitude, hover thrust plus a PD on height (the vehicle reports NED)."""
    hover, z_ref = 0.5, 1.5  # MPC_THR_HOVER of square4
    gcs.command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 10_000)
    gcs.stream_setpoints(0.5, thrust=0.0)
    assert gcs.command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == mavlink2.MAV_RESULT_ACCEPTED
    main, sub = Px4Mode.OFFBOARD.value
    assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 129, main, sub).result == mavlink2.MAV_RESULT_ACCEPTED
    heights, thrusts = [], []
    t0 = time.monotonic()
    while time.monotonic() - t0 < 6.0:
        lp = gcs.latest("LOCAL_POSITION_NED")
        up, vup = -lp.z, -lp.vz
        thrust = float(np.clip(hover * (1.0 + 0.4 * (z_ref - up) - 0.5 * vup), 0.0, 1.0))
        gcs.setpoint(thrust=thrust)
        gcs.pump(0.02)
        if time.monotonic() - t0 > 4.0:
            heights.append(up)
            thrusts.append(thrust)
    assert np.max(np.abs(np.array(heights) - z_ref)) < 0.1
    assert np.mean(thrusts) == pytest.approx(hover, abs=0.01)  # thrust 0.5 * F_max = m g
    att = gcs.latest("ATTITUDE")
    assert max(abs(att.roll), abs(att.pitch)) < 1e-3
    assert gcs.latest("EXTENDED_SYS_STATE").landed_state == mavlink2.MAV_LANDED_STATE_IN_AIR
    assert gcs.latest("HEARTBEAT").custom_mode == Px4Mode.OFFBOARD.custom_mode
    # The ground side's end of flight: LAND, then wait for the disarm in HEARTBEAT.
    main, sub = Px4Mode.LAND.value
    assert gcs.command(mavlink2.MAV_CMD_DO_SET_MODE, 129, main, sub).result == mavlink2.MAV_RESULT_ACCEPTED
    gcs.wait_for("HEARTBEAT", lambda m: not m.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED, timeout=6.0,
                 since=time.monotonic())
    assert abs(gcs.latest("LOCAL_POSITION_NED").z) < 1e-6


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_exits_cleanly_within_one_second(sig: int) -> None:
    vp: VehicleProcess = start_vehicle()
    client = MavClient(vp.vehicle_port, local_port=vp.gcs_port)
    try:
        client.wait_for("HEARTBEAT", timeout=10.0)
        t0 = time.monotonic()
        vp.proc.send_signal(sig)
        rc = vp.proc.wait(timeout=5.0)
        assert time.monotonic() - t0 < 1.0
        assert rc == 0
        assert "stats: " in vp.output() and "Traceback" not in vp.output()
    finally:
        client.close()
        vp.stop()
        vp.log_file.close()


@pytest.mark.parametrize(
    "override, expect",
    [
        ("vehicle.mass_kg=-1", "vehicle.mass_kg"),
        ("vehicle.physics_hz=fast", "vehicle.physics_hz"),
        ("vehicle.offboard_loss_action=rtl", "vehicle.offboard_loss_action"),
    ],
)
def test_bad_config_names_file_and_key(override: str, expect: str) -> None:
    r = subprocess.run([sys.executable, "-m", "simvehicle", "--config", str(CONFIG), "--id", "1", "--set", override],
                       cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert str(CONFIG) in r.stderr and expect in r.stderr


def test_unknown_agent_id_is_a_config_error() -> None:
    r = subprocess.run([sys.executable, "-m", "simvehicle", "--config", str(CONFIG), "--id", "9"],
                       cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert r.returncode == 2 and "no agent with id 9" in r.stderr
