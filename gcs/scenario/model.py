"""Typed scenario: everything a run needs, validated before any process starts."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from gcs.control.attitude import CommandFilterParams
from gcs.control.graph import Graph
from gcs.control.observer import ObserverGains
from gcs.control.position import ThrustLimits
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.trajectory import Trajectory
from gcs.control.tsmc import TsmcGains
from gcs.mavlink.px4 import (
    PX4_GCS_LINK_BASE_PORT,
    PX4_ONBOARD_GCS_BASE_PORT,
    PX4_ONBOARD_VEHICLE_BASE_PORT,
    QGC_PORT,
    VehicleEndpoints,
    vehicle_endpoints,
)
from gcs.errors import InputError
from gcs.mavlink.signing import SigningSpec

from .impairments import LinksSpec

ZENOH_DEFAULT_PORT = 7447  # Zenoh's conventional port
RELAY_BASE_PORT = 15540  # free of PX4 SITL's ranges (14540+, 14580+, 18570+, 14550, 14030+, 13030+, 14280+)


class ScenarioError(InputError):
    """A scenario that cannot be flown; the message names file, key and what was expected."""


@dataclass(frozen=True)
class Home:
    lat_deg: float = 47.397742  # PX4 SITL default home (Zurich)
    lon_deg: float = 8.545594
    alt_m: float = 488.0


@dataclass(frozen=True)
class NoiseSpec:
    position_m: float = 0.0
    velocity_mps: float = 0.0
    attitude_rad: float = 0.0
    seed: int = 0


@dataclass(frozen=True)
class VehicleSpec:
    """A simulated vehicle: physics, the inner attitude loop and its PX4-like behaviour."""

    model: QuadrotorParams = field(default_factory=QuadrotorParams)
    physics_hz: float = 1000.0
    attitude_hz: float = 500.0
    attitude_gains: TsmcGains = field(default_factory=lambda: TsmcGains(2.0, 0.5, 5.0, 0.1, 1e-3))
    command_filter: CommandFilterParams = field(default_factory=CommandFilterParams)
    hold_gains: TsmcGains = field(default_factory=lambda: TsmcGains(1.0, 0.5, 2.0, 0.2, 5e-2))
    offboard_loss_timeout_s: float = 1.0  # COM_OF_LOSS_T
    offboard_loss_action: str = "hold"  # COM_OBL_RC_ACT equivalent: hold | land
    land_speed_mps: float = 0.7
    disarm_after_land_s: float = 2.0  # COM_DISARM_LAND
    disarm_preflight_s: float = 10.0  # COM_DISARM_PRFLT
    gcs_loss_timeout_s: float = 10.0  # COM_DL_LOSS_T
    wind_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    position_estimate: bool = True  # False: no position estimate (PX4 without GPS or vision): no position streams


@dataclass(frozen=True)
class SafetyLimits:
    """Checked by the agent on the vehicle's measured state; a breach commands `action` and is reported."""

    max_tilt_rad: float = math.radians(60.0)
    max_speed_mps: float = 10.0
    ceiling_m: float = 50.0  # world z
    geofence_min_m: tuple[float, float, float] = (-100.0, -100.0, -1.0)
    geofence_max_m: tuple[float, float, float] = (100.0, 100.0, 50.0)
    action: str = "hold"  # hold | land
    min_separation_m: float = 1.0  # no two formation slots (nor spawn points) closer than this


@dataclass(frozen=True)
class AgentLink:
    """Where the agent finds its vehicle (pymavlink connection string) and which system it is."""

    connection: str | None = None  # None: the PX4 SITL convention from the mavlink ports
    target_system: int | None = None  # None: the agent id
    target_component: int = 1
    vehicle_port: int | None = None  # None: mavlink.vehicle_base_port + instance index
    gcs_port: int | None = None  # None: mavlink.gcs_base_port + instance index
    gcs_link_port: int | None = None  # None: mavlink.gcs_link_base_port + instance index


@dataclass(frozen=True)
class AgentSpec:
    id: int  # the vehicle's MAVLink system id (1-254); PX4 instance index = position in the agents list
    offset_m: tuple[float, float, float]  # f_i, desired deviation from the leader (Def. 1)
    spawn_m: tuple[float, float, float]  # world ENU spawn point = origin of its LOCAL_POSITION_NED
    vehicle: VehicleSpec
    link: AgentLink = field(default_factory=AgentLink)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    zenoh_connect: tuple[str, ...] = ()  # this agent's routers, instead of zenoh.connect


@dataclass(frozen=True)
class DelayCompensation:
    """Beyond the paper: the vehicle's state predicted over the link delay (docs/control.md, "link-delay compensation")."""

    enabled: bool = True
    bandwidth_rad_s: float | None = None  # the vehicle's attitude response; None: its command filter's
    covered_s: float = 0.25  # prediction horizon covered at full gains; beyond it the gains are lowered
    gain_floor: float = 0.3  # the lowest gain scale


@dataclass(frozen=True)
class ControlSpec:
    rate_hz: float = 100.0
    observer: ObserverGains = field(default_factory=ObserverGains)
    observer_order: int = 2  # control.observer.order: 2 (eq. 8) | 3 (with the leader's acceleration)
    position_gains: TsmcGains = field(default_factory=TsmcGains)
    feedforward: bool = False  # control.position_gains.feedforward: the estimate's acceleration into eq. 15
    limits: ThrustLimits = field(default_factory=ThrustLimits)
    yaw_rad: float = 0.0  # psi_d, world ENU
    neighbour_timeout_s: float = 0.5
    telemetry_hz: float = 100.0  # LOCAL_POSITION_NED rate requested from the vehicle
    offboard_prestream_s: float = 1.0  # setpoints streamed before arming / OFFBOARD
    heartbeat_timeout_s: float = 10.0
    land_timeout_s: float = 15.0
    frame: str = "origin"  # origin: LOCAL_POSITION_NED + spawn/origin offset; global: GLOBAL_POSITION_INT vs home
    delay_compensation: DelayCompensation = field(default_factory=DelayCompensation)
    resume: str = "auto"  # after a link outage: auto (re-engage on its own) | hold (leave the vehicle holding)


@dataclass(frozen=True)
class LeaderSpec:
    trajectory: Trajectory
    rate_hz: float = 50.0


@dataclass(frozen=True)
class MavlinkSpec:
    host: str = "127.0.0.1"  # where the vehicles are: the agents' default endpoint (PX4 SITL's ports on it)
    listen_host: str | None = None  # what a simulated vehicle binds (None: host; 0.0.0.0 for agents elsewhere)
    remote_host: str | None = None  # where a simulated vehicle's onboard link sends (PX4's -t; None: host)
    vehicle_base_port: int = PX4_ONBOARD_VEHICLE_BASE_PORT  # vehicle i listens on base + i (PX4 onboard link)
    gcs_base_port: int = PX4_ONBOARD_GCS_BASE_PORT  # vehicle i sends to base + i, where its agent listens
    gcs_link: bool = True  # a second MAVLink instance per vehicle, for QGroundControl / MAVProxy
    gcs_link_base_port: int = PX4_GCS_LINK_BASE_PORT  # vehicle i listens on base + i
    gcs_link_remote_port: int = QGC_PORT  # and sends there (QGroundControl's default)
    relay_base_port: int = RELAY_BASE_PORT  # with emulated links, agent i listens on base + i behind the relay
    signing: SigningSpec = field(default_factory=SigningSpec)


@dataclass(frozen=True)
class ZenohSpec:
    mode: str = "peer"  # peer: a mesh with the launcher as the first contact; client: through routers
    listen_host: str = "127.0.0.1"
    launcher_port: int = ZENOH_DEFAULT_PORT  # the launcher's fixed endpoint that every child dials (peer mode)
    connect: tuple[str, ...] = ()  # router endpoints (client mode) or extra peers
    credentials_file: str | None = None  # user:password lines; each process logs in as its role
    tls_root_ca: str | None = None  # CA that signed the routers' certificates (tls/... endpoints)
    tls_cert: str | None = None  # mutual TLS: each process's client certificate, `{role}` in the path
    tls_key: str | None = None  # and its private key (e.g. certs/{role}.key)


MAX_YAW_DEG = 360.0  # the formation's yaw: within a full turn either way (the setpoint guard refuses more)
ONE_PROCESS_EACH_UP_TO = 4  # agents: up to this many, one process per vehicle (as PX4 SITL) and per agent
MAX_PER_HOST = 32  # vehicles or agents in one hosting process (a batched step costs about the same for 2 as for 32)


def per_host(n: int) -> int:
    """As few hosts as hold n vehicles (or agents), of equal size: how many each host holds."""
    hosts = -(-n // MAX_PER_HOST)
    return -(-n // hosts) if n else 1


VEHICLE_SOURCES = ("simulated", "external")  # sim.vehicles: gcs up starts simvehicles, or flies vehicles it found


@dataclass(frozen=True)
class SimSpec:
    """How `gcs up` runs the SITL swarm on this machine (not what it flies)."""

    vehicles: str = "simulated"  # simulated: gcs up starts a simvehicle per agent; external: PX4 SITL or real ones
    vehicles_per_process: int | None = None  # None: the launcher chooses (one each up to 4 agents)
    agents_per_process: int | None = None  # None (auto): as the vehicles; several: `gcs agent --ids` (one loop)
    lockstep: bool = False  # vehicles, agents and leader on one simulated clock (`gcs up --lockstep`)
    epoch_s: float = 0.0  # lockstep: the wall time simulated time 0 stands for (set by the launcher)
    compiled_physics: bool = True  # a vehicle host's batch stepped by the compiled laws (numba); false: numpy


@dataclass(frozen=True)
class PreflightSpec:
    """The gate every vehicle passes before anything arms (as QGroundControl's checklist), checked by its agent."""

    timeout_s: float = 5.0  # after the first HEARTBEAT: how long the agent waits for the vehicle's answers
    min_position_rate_hz: float = 20.0  # slower position streams fail the gate (below 90 % of telemetry_hz: a warning)
    min_battery: float = 0.25  # remaining charge (0..1) below which a vehicle is refused (below twice: a warning)
    hover_thrust_tolerance: float = 0.05  # |MPC_THR_HOVER - vehicle.hover_thrust| allowed (twice: refused)


START_FAILURE_POLICIES = ("land", "hold")


@dataclass(frozen=True)
class StartSpec:
    """How the coordinator starts the swarm and watches its take-off."""

    wait_s: float = 60.0  # for every agent of every machine to pass its preflight gate
    engage_timeout_s: float = 20.0  # from the arm order until every vehicle is armed in OFFBOARD
    airborne_within_s: float = 5.0  # after the synchronised start every vehicle is this far up, or the flight fails
    airborne_min_m: float = 0.3  # above its spawn point
    on_failure: str = "land"  # a vehicle lost during the start or the flight: the swarm lands, or holds


RESTART_POLICIES = ("on-failure", "never")
LOSS_POLICIES = ("repin", "hold", "land")


@dataclass(frozen=True)
class SupervisionSpec:
    """What the launcher does when one of its children dies in flight, as systemd's Restart= and ROS 2 launch's
    respawn do, and how the graph is repaired around an agent that is gone."""

    restart: str = "on-failure"  # a dead agent or leader is started again (never: it stays dead)
    max_restarts: int = 3  # at most this many restarts of one child within window_s; then it stays dead
    window_s: float = 60.0  # the window max_restarts counts in
    on_loss: str = "repin"  # an agent lost in flight: repin (its out-neighbours cut from it, every agent left without
    # a path to the leader pinned to it, a new topology version), hold (the swarm holds) or land (the swarm lands)


@dataclass(frozen=True)
class Criteria:
    settle_threshold_m: float = 0.1
    settle_by_s: float = 5.0  # every agent's formation error stays below the threshold after this
    steady_max_m: float = 0.1


@dataclass(frozen=True)
class ScheduledChange:
    """A topology edit the launcher publishes `at_s` seconds after the synchronised start."""

    at_s: float
    edit: dict  # W / B / observer_gains / leader / cut / link, see gcs.topology.document.apply_edit
    force: bool = False


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str  # the file it came from, for messages
    swarm_id: str
    duration_s: float
    agents: tuple[AgentSpec, ...]
    topology: Graph  # W, B over the agent ids
    leader: LeaderSpec
    control: ControlSpec
    mavlink: MavlinkSpec
    zenoh: ZenohSpec
    criteria: Criteria
    home: Home
    topology_schedule: tuple[ScheduledChange, ...] = ()
    links: LinksSpec = field(default_factory=LinksSpec)
    sim: SimSpec = field(default_factory=SimSpec)
    preflight: PreflightSpec = field(default_factory=PreflightSpec)
    start: StartSpec = field(default_factory=StartSpec)
    supervision: SupervisionSpec = field(default_factory=SupervisionSpec)
    swarm_instance: int = 0  # swarm instance K: every port above is already moved by K * INSTANCE_PORT_STRIDE

    @property
    def n(self) -> int:
        return len(self.agents)

    @cached_property
    def ids(self) -> tuple[int, ...]:
        return tuple(a.id for a in self.agents)

    @cached_property
    def _index(self) -> dict[int, int]:
        return {a.id: k for k, a in enumerate(self.agents)}

    def instance_index(self, agent_id: int) -> int:
        """PX4's instance index of an agent: its position in the agents list (ports follow it)."""
        self.agent(agent_id)
        return self._index[agent_id]

    def endpoints(self, agent_id: int) -> VehicleEndpoints:
        """The agent's vehicle on the onboard link: sysid = agent id, ports by instance unless given."""
        m, link = self.mavlink, self.agent(agent_id).link
        return vehicle_endpoints(agent_id, self.instance_index(agent_id), m.host, m.vehicle_base_port, m.gcs_base_port,
                                 link.vehicle_port, link.gcs_port)

    def gcs_link_port(self, agent_id: int) -> int:
        """Where the vehicle's GCS link listens (PX4: 18570 + i)."""
        given = self.agent(agent_id).link.gcs_link_port
        return self.mavlink.gcs_link_base_port + self.instance_index(agent_id) if given is None else given

    def agent(self, agent_id: int) -> AgentSpec:
        k = self._index.get(agent_id)
        if k is not None:
            return self.agents[k]
        raise ScenarioError(f"{self.source}: no agent with id {agent_id} (ids are {[a.id for a in self.agents]})")

    @property
    def offsets(self) -> np.ndarray:
        return np.array([a.offset_m for a in self.agents], dtype=float)

    @property
    def spawns(self) -> np.ndarray:
        return np.array([a.spawn_m for a in self.agents], dtype=float)
