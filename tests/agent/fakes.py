"""In-memory stand-ins for the agent's outside world: a clock, a PX4-like vehicle behind a link, a bus."""
from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs.agent.loop import Agent
from gcs.agent.offboard import Phase
from gcs.agent.reporting import Recorder
from gcs.bus.latest import Fresh
from gcs.bus.messages import AgentStatus, Estimate, LeaderState
from gcs.bus.start_messages import PreflightReport, SwarmStage
from gcs.control.frames import euler_to_quat, quat_enu_flu_to_ned_frd
from gcs.mavlink.fixed_frames import plain_frame_id
from gcs.mavlink.codec import MavCodec
from gcs.mavlink.link import LinkCounters
from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.mavlink.swarm_frame import world_to_local_ned
from gcs.scenario import load_scenario

SQUARE4 = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


class FakeClock:
    def __init__(self, t: float = 1000.0, wall_offset: float = 1.7e9) -> None:
        self.t, self.wall_offset = t, wall_offset

    def now(self) -> float:
        return self.t

    def wall(self) -> float:
        return self.t + self.wall_offset

    def sleep_until(self, t: float) -> None:
        self.t = max(self.t, t)


@dataclass
class FakeVehicle:
    """What a PX4 reports: state in the swarm ENU frame, arming and mode, changed by the agent's commands."""

    spawn: np.ndarray
    p: np.ndarray
    v: np.ndarray = field(default_factory=lambda: np.zeros(3))
    armed: bool = False
    mode: Px4Mode = Px4Mode.HOLD
    landed_state: int = mavlink2.MAV_LANDED_STATE_ON_GROUND
    telemetry: bool = True  # False: position telemetry frozen (the link still carries heartbeats)
    params: dict = field(default_factory=lambda: dict(FAKE_PX4_PARAMS))  # what PARAM_REQUEST_READ reads


# A PX4 set up as square4 needs it (the agent's preflight gate reads these; MAV_SYS_ID is the link's sysid)
FAKE_PX4_PARAMS = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 5, "MPC_THR_HOVER": 0.5, "COM_RC_IN_MODE": 4,
                   "COM_DISARM_PRFLT": 10.0, "GF_ACTION": 0, "GF_MAX_HOR_DIST": 0.0, "GF_MAX_VER_DIST": 0.0}
INT_PARAMS = {"MAV_SYS_ID", "COM_OBL_RC_ACT", "COM_RC_IN_MODE", "GF_ACTION"}


class FakeLink:
    """The agent's VehicleLink to a FakeVehicle: telemetry at `telemetry_hz`, heartbeats at 1 Hz, commands
    acted on at once. `wait` advances the fake clock to the next sample (or the timeout)."""

    def __init__(self, clock: FakeClock, vehicle: FakeVehicle, sysid: int = 1, telemetry_hz: float = 100.0) -> None:
        self.clock, self.vehicle = clock, vehicle
        self.target_system, self.target_component = sysid, mavlink2.MAV_COMP_ID_AUTOPILOT1
        self.counters = LinkCounters()
        self._ours = self.codec = MavCodec(245, 190)  # the agent's end (plain: a host's outbox packs its frames)
        self._theirs = MavCodec(sysid, 1)
        self.sent: list = []
        self._period = 1.0 / telemetry_hz
        self._next_sample = clock.now()
        self._next_heartbeat = clock.now()
        self._inbox: list = []
        self._boot = clock.now()

    @property
    def mav(self) -> "mavlink2.MAVLink":
        return self._ours.mav

    def send(self, msg) -> None:
        self.send_frame(self._ours.encode(msg))

    def send_frame(self, frame: bytes) -> None:
        [msg] = self._theirs.decode(frame).messages  # as the vehicle would read it
        self.sent.append(msg)
        self.counters.sent += 1
        v = self.vehicle
        if msg.get_type() == "COMMAND_LONG":
            if msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
                v.armed = msg.param1 == 1.0
            elif msg.command == mavlink2.MAV_CMD_DO_SET_MODE:
                v.mode = Px4Mode.from_set_mode(int(msg.param2), int(msg.param3)) or v.mode
                if v.mode is Px4Mode.LAND:  # this fake lands at once, and PX4 disarms on touchdown
                    v.landed_state, v.armed = mavlink2.MAV_LANDED_STATE_ON_GROUND, False
            self._inbox.append(self._theirs.mav.command_ack_encode(msg.command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0,
                                                                    245, 190))
            if msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
                self._answer(int(msg.param1))
        elif msg.get_type() == "PARAM_REQUEST_READ":
            self._param(msg.param_id)

    def _param(self, name: str) -> None:
        """PARAM_VALUE as PX4 sends it: integers bytewise in the float field."""
        values = {**self.vehicle.params, "MAV_SYS_ID": self.target_system}
        if name not in values:
            return
        if name in INT_PARAMS:
            value = struct.unpack("<f", struct.pack("<i", int(values[name])))[0]
            kind = mavlink2.MAV_PARAM_TYPE_INT32
        else:
            value, kind = float(values[name]), mavlink2.MAV_PARAM_TYPE_REAL32
        self._inbox.append(self._theirs.mav.param_value_encode(name.encode(), value, kind, len(values), 0))

    def _answer(self, msg_id: int) -> None:
        """REQUEST_MESSAGE: a healthy PX4 on the ground."""
        mav, m = self._theirs.mav, mavlink2
        if msg_id == m.MAVLINK_MSG_ID_SYS_STATUS:
            bits = m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            self._inbox.append(mav.sys_status_encode(bits, bits, bits, 0, 16200, -1, 95, 0, 0, 0, 0, 0, 0))
        elif msg_id == m.MAVLINK_MSG_ID_ESTIMATOR_STATUS:
            self._inbox.append(mav.estimator_status_encode(0, 0x33F, 0, 0, 0, 0, 0, 0, 0, 0))
        elif msg_id == m.MAVLINK_MSG_ID_GPS_RAW_INT:
            self._inbox.append(mav.gps_raw_int_encode(0, 3, 0, 0, 0, 70, 70, 0, 0, 12))
        elif msg_id == m.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._inbox.append(mav.autopilot_version_encode(0, 0x010E0000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                            0, 0, 0))

    def setpoints(self) -> list:
        return [m for m in self.sent if m.get_type() == "SET_ATTITUDE_TARGET"]

    def commands(self, command: int) -> list:
        return [m for m in self.sent if m.get_type() == "COMMAND_LONG" and m.command == command]

    def _produce(self, now: float) -> None:
        v, mav = self.vehicle, self._theirs.mav
        boot_ms = int((now - self._boot) * 1000)
        if now >= self._next_heartbeat:
            self._next_heartbeat += 1.0
            base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
            self._inbox.append(mav.heartbeat_encode(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base,
                                                    v.mode.custom_mode, mavlink2.MAV_STATE_ACTIVE, 3))
            self._inbox.append(mav.extended_sys_state_encode(0, v.landed_state))
        while now >= self._next_sample:
            self._next_sample += self._period
            if v.telemetry:
                ned, vned = world_to_local_ned(v.p, v.v, v.spawn)
                self._inbox.append(mav.local_position_ned_encode(boot_ms, *ned, *vned))
                q = quat_enu_flu_to_ned_frd(euler_to_quat(np.zeros(3)))
                self._inbox.append(mav.attitude_quaternion_encode(boot_ms, *q, 0.0, 0.0, 0.0, (1, 0, 0, 0)))

    def wait(self, timeout_s: float) -> bool:
        self.waits = getattr(self, "waits", 0) + 1
        until = self.clock.now() + max(0.0, timeout_s)
        due = min(self._next_sample, self._next_heartbeat)
        self.clock.sleep_until(min(until, due))
        self._produce(self.clock.now())
        return bool(self._inbox)

    def poll(self) -> list:
        return self.drain({})[0]

    def drain(self, plain) -> tuple[list, dict[int, list[bytes]]]:
        """As `MavlinkLink.drain`: through the real codec, as the wire would carry them, plain frames apart."""
        self._produce(self.clock.now())
        out, self._inbox = self._inbox, []
        msgs, frames = [], {}
        for raw in out:
            data = self._theirs.encode(raw)
            msg_id = plain_frame_id(data, plain)
            if msg_id is not None:
                frames.setdefault(msg_id, []).append(data)
            else:
                msgs.extend(self._ours.decode(data).messages)
        self.counters.received += len(msgs) + sum(map(len, frames.values()))
        return msgs, frames


@dataclass
class FakeBus:
    """The SwarmBus: what the agent would hear (set by the test) and what it published."""

    clock: FakeClock
    estimates: dict[int, Fresh[Estimate] | None] = field(default_factory=dict)
    leader: Fresh[LeaderState] | None = None
    t0: float | None = None
    topology: object | None = None  # a TopologyDoc the bus decoded
    lost_ids: set[int] = field(default_factory=set)
    dropped: int = 0
    subscribed: tuple[set[int], bool] = (set(), False)
    published: list[Estimate] = field(default_factory=list)
    statuses: list[AgentStatus] = field(default_factory=list)
    acks: list[int] = field(default_factory=list)
    vehicle_alive: bool = False
    swarm_command: object | None = None  # a SwarmCommand the bus decoded, taken once
    swarm_stage: str | None = "arming"  # the coordinator's word (None: no coordinator has spoken)
    reports: list[PreflightReport] = field(default_factory=list)

    def stage(self):
        if self.swarm_stage is None:
            return None
        return Fresh(SwarmStage(1, self.clock.wall(), self.swarm_stage), self.clock.now(), 1)

    def publish_preflight(self, report: PreflightReport) -> None:
        self.reports.append(report)

    def command(self):
        cmd, self.swarm_command = self.swarm_command, None
        return cmd

    def hear(self, j: int, est: Estimate, age_s: float = 0.0) -> None:
        self.estimates[j] = Fresh(est, self.clock.now() - age_s, est.seq)

    def hear_leader(self, p0: np.ndarray, v0: np.ndarray, age_s: float = 0.0) -> None:
        self.leader = Fresh(LeaderState(1, self.clock.wall(), 0.0, p0, v0, np.zeros(3)), self.clock.now() - age_s, 1)

    def set_neighbours(self, neighbour_ids: set[int], hears_leader: bool) -> None:
        self.subscribed = (set(neighbour_ids), hears_leader)
        self.estimates = {j: self.estimates.get(j) for j in neighbour_ids}

    def neighbour_estimates(self) -> dict[int, Fresh[Estimate] | None]:
        return dict(self.estimates)

    def leader_state(self) -> Fresh[LeaderState] | None:
        return self.leader if self.subscribed[1] else None

    def lost(self) -> set[int]:
        return set(self.lost_ids)

    def start_time(self) -> float | None:
        return self.t0

    def topology_update(self):
        doc, self.topology = self.topology, None
        return doc

    def publish_estimate(self, est: Estimate) -> None:
        self.published.append(est)

    def publish_status(self, st: AgentStatus) -> None:
        self.statuses.append(st)

    def publish_ack(self, version: int) -> None:
        self.acks.append(version)

    def set_vehicle_alive(self, alive: bool) -> None:
        self.vehicle_alive = alive


# -- hosted agents on fakes (tests of AgentHost) ----------------------------------------------------
class CountingClock(FakeClock):
    def __init__(self) -> None:
        super().__init__()
        self.sleeps = 0

    def sleep_until(self, t: float) -> None:
        self.sleeps += t > self.t  # a wait that lets time pass
        super().sleep_until(t)


def hosted(ids=(1, 2, 3), past_gate: bool = False):
    """Agents on fake vehicles already in the air (a rejoin); `past_gate`: their preflight gate and the
    coordinator's order already behind them, so every tick runs the law from the first."""
    sc = load_scenario(SQUARE4)
    clock = CountingClock()
    agents, links, buses = [], [], []
    for i in ids:
        spawn = np.array(sc.agent(i).spawn_m)
        vehicle = FakeVehicle(spawn=spawn, p=spawn + np.array([0.0, 0.0, 3.0]),
                              landed_state=mavlink2.MAV_LANDED_STATE_IN_AIR)
        link, bus = FakeLink(clock, vehicle, sysid=i), FakeBus(clock)
        bus.t0 = clock.wall()
        agents.append(Agent(scenario=sc, spec=sc.agent(i), link=link, bus=bus, recorder=Recorder(None, i), clock=clock))
        if past_gate:
            agents[-1].seq.phase = Phase.PRESTREAM
        links.append(link)
        buses.append(bus)
    return sc, clock, agents, links, buses


class StallingClock(FakeClock):
    """A machine too busy for a moment: the wait after `at_sleep` waits ends `stall_s` late."""

    def __init__(self, at_sleep: int, stall_s: float) -> None:
        super().__init__()
        self.sleeps, self.at_sleep, self.stall_s = 0, at_sleep, stall_s

    def sleep_until(self, t: float) -> None:
        self.sleeps += 1
        super().sleep_until(t + (self.stall_s if self.sleeps == self.at_sleep else 0.0))
