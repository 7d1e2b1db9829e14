"""A vehicle driven in-process (MemoryTransport, fake clock) and pymavlink clients talking to it byte for byte."""
from __future__ import annotations

import math
import struct
from collections import deque
from pathlib import Path

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.memory import MemoryTransport
from gcs.mavlink.px4 import GCS_SYSTEM_ID, MAV_COMP_ID_MISSIONPLANNER, mavlink2
from gcs.scenario import load_scenario
from simvehicle.host import VehicleHost

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
WAKE_S = 0.005


class InProcessVehicle:
    """One vehicle on memory transports; `run` advances its fake clock and decodes what it sent."""

    def __init__(self, *overrides: str, agent: int = 1, config: Path = CONFIG, sysid: int = GCS_SYSTEM_ID,
                 compid: int = MAV_COMP_ID_MISSIONPLANNER, flight_log_dir: Path | None = None) -> None:
        self.scenario = load_scenario(config, ["mavlink.gcs_link=false", *overrides])
        self.t = 0.0
        self.host = VehicleHost(self.scenario, (agent,), now=0.0, transports=lambda _ep: MemoryTransport(),
                                wall=1.7e9, flight_log_dir=flight_log_dir)  # a host of one, as `simvehicle --id`
        self.vehicle = self.host.vehicles[0]
        self.transport: MemoryTransport = self.vehicle.server.transport
        self.codec = MavCodec(sysid, compid)
        self.mav = self.codec.mav
        self.inbox: deque = deque()  # decoded messages from the vehicle, oldest first
        self.host.tick(0.0)

    def send(self, msg: "mavlink2.MAVLink_message") -> None:
        self.transport.deliver(self.codec.encode(msg))

    def send_bytes(self, data: bytes) -> None:
        self.transport.deliver(bytes(data))

    def step(self) -> None:
        self.t += WAKE_S
        self.host.tick(self.t)
        for data in self.transport.take_sent():
            self.inbox.extend(self.codec.decode(data).messages)

    def run(self, seconds: float) -> list:
        """Advance `seconds` of fake time; the messages the vehicle sent meanwhile."""
        out = []
        for _ in range(max(1, round(seconds / WAKE_S))):
            self.step()
            out.extend(self.inbox)
            self.inbox.clear()
        return out

    def wait_for(self, kind: str, pred=lambda m: True, timeout: float = 2.0):
        for _ in range(max(1, round(timeout / WAKE_S))):
            self.step()
            while self.inbox:
                m = self.inbox.popleft()
                if m.get_type() == kind and pred(m):
                    return m
        raise AssertionError(f"no {kind} within {timeout} s of fake time")

    def close(self) -> None:
        self.host.close()


def command(v: InProcessVehicle, cmd: int, *p: float) -> int:
    """COMMAND_LONG to vehicle 1 (the parameters not given NaN, as MAVSDK leaves them); the ACK's result."""
    v.send(v.mav.command_long_encode(1, 1, cmd, 0, *(list(p) + [math.nan] * (7 - len(p)))))
    return v.wait_for("COMMAND_ACK", lambda m: m.command == cmd).result


def set_param(v: InProcessVehicle, name: str, value: float, kind: int = mavlink2.MAV_PARAM_TYPE_REAL32) -> None:
    """PARAM_SET on vehicle 1, waiting for its PARAM_VALUE; an INT32 goes bytewise, as PX4 carries it."""
    if kind == mavlink2.MAV_PARAM_TYPE_INT32:
        value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    v.send(v.mav.param_set_encode(1, 1, name.encode(), value, kind))
    v.wait_for("PARAM_VALUE", lambda m: m.param_id == name)


class _Writer:
    def __init__(self, target: InProcessVehicle) -> None:
        self.target = target

    def write(self, data: bytes) -> None:
        self.target.send_bytes(data)


class PymavlinkMaster:
    """What pymavlink's client classes (mavftp.MAVFTP) need of a mavutil connection, on the in-process vehicle:
    `mav` packs into the vehicle's inbox, `recv_match` advances its clock until a matching message arrives."""

    def __init__(self, target: InProcessVehicle, source_system: int = 255, source_component: int = 190) -> None:
        self.target = target
        self.source_system, self.source_component = source_system, source_component
        self.mav = mavlink2.MAVLink(_Writer(target), srcSystem=source_system, srcComponent=source_component)
        self.target_system, self.target_component = target.vehicle.endpoints.system_id, 1

    def recv_match(self, type=None, blocking=False, timeout=None, condition=None):  # noqa: A002 (pymavlink's names)
        kinds = [type] if isinstance(type, str) else type
        for _ in range(max(1, round((timeout or WAKE_S) / WAKE_S))):
            if not self.target.inbox:
                self.target.step()
            while self.target.inbox:
                m = self.target.inbox.popleft()
                if kinds is None or m.get_type() in kinds:
                    return m
        return None
