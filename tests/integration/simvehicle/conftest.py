"""Fixtures: the vehicle of agent 1 as a subprocess, and a client on the controller's port."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Iterator

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the harness module next to this file
from simvehicle_harness import MavClient, VehicleProcess, start_vehicle  # noqa: E402


@pytest.fixture
def vehicle(request) -> Iterator[VehicleProcess]:
    """The vehicle of agent 1; overrides from `@pytest.mark.vehicle_overrides(...)` if present."""
    marker = request.node.get_closest_marker("vehicle_overrides")
    vp = start_vehicle(*(marker.args if marker else ()))
    try:
        yield vp
    finally:
        vp.stop()
        print(vp.output())  # shown by pytest when the test fails
        vp.log_file.close()


@pytest.fixture
def gcs(vehicle: VehicleProcess) -> Iterator[MavClient]:
    """A client on the controller's fixed port; it hears heartbeats from the vehicle's boot."""
    c = MavClient(vehicle.vehicle_port, local_port=vehicle.gcs_port)
    try:
        c.wait_for("HEARTBEAT", timeout=10.0)  # the subprocess imports numpy and pymavlink first
        yield c
    finally:
        c.close()


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "vehicle_overrides(*keys): scenario --set overrides for the vehicle fixture")
