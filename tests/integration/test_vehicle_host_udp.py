"""Hosted vehicles on real UDP sockets: one readiness check per wake for every link of every vehicle."""
from __future__ import annotations

import socket
import time
from pathlib import Path

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.px4 import mavlink2
from gcs.scenario import load_scenario
from simvehicle.host import VehicleHost
from simvehicle.vehicle import udp_transport

from .conftest import free_port_block

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def test_hosted_vehicles_on_udp_read_only_where_datagrams_wait():
    """Real sockets: one readiness check per wake for every link; a datagram to one vehicle reaches it alone."""
    sc = load_scenario(CONFIG, [f"mavlink.vehicle_base_port={free_port_block(4)}",
                                f"mavlink.gcs_base_port={free_port_block(4)}", "mavlink.gcs_link=false"])
    host = VehicleHost(sc, (1, 2, 3), now=0.0, transports=udp_transport)
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert host._selector is not None
        codec = MavCodec(255, mavlink2.MAV_COMP_ID_MISSIONPLANNER)
        arm = codec.encode(codec.mav.command_long_encode(2, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0,
                                                         0, 0, 0))
        gcs.sendto(arm, ("127.0.0.1", host.vehicles[1].endpoints.vehicle_port))
        for k in range(1, 40):
            host.tick(0.005 * k)
            if host.vehicles[1].fsm.armed:
                break
            time.sleep(0.005)
        assert [v.fsm.armed for v in host.vehicles] == [False, True, False]
    finally:
        gcs.close()
        host.close()
