"""The vehicle of an agent lost in flight and not restarted holds on its own (offboard loss), which leaves it to be
rejoined by hand (`gcs agent ... --id N`); when the swarm lands, the launcher lands it too if nobody did, or it
would never come down. Over the vehicle's onboard MAVLink link, as a ground station would: NAV_LAND (COMMAND_LONG) until it is acknowledged, then its HEARTBEAT is watched until it reports disarmed,
or `timeout_s` passes. `OrphanLanding.step(now)` does one period's worth (no blocking, no clock of its own)."""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Callable

from gcs.mavlink.codec import MavCodec
from gcs.mavlink.endpoint import Transport
from gcs.mavlink.px4 import GCS_SYSTEM_ID, VehicleEndpoints, mavlink2
from gcs.mavlink.udp import PeerPolicy, UdpTransport
from gcs.scenario.ids import id_list

log = logging.getLogger("gcs.launcher")

LAUNCHER_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER
COMMAND_RETRY_S = 1.0  # NAV_LAND again while it is not acknowledged


@dataclass(frozen=True, kw_only=True)
class LandingOutcome:
    agent_id: int
    landed: bool  # the vehicle reported disarmed
    after_s: float  # since the landing began
    sentence: str


def udp_to_vehicle(ep: VehicleEndpoints) -> Transport:
    """A link to the vehicle's onboard port from an ephemeral one: the vehicle (simvehicle, PX4 SITL) answers
    whoever last spoke to it."""
    return UdpTransport(("0.0.0.0" if ep.host not in ("127.0.0.1", "localhost") else ep.host, 0),
                        (ep.host, ep.vehicle_port), PeerPolicy.FIXED, f"launcher->vehicle {ep.system_id}")


class OrphanLanding:
    def __init__(self, agent_id: int, ep: VehicleEndpoints, now: float, timeout_s: float,
                 transport: Callable[[VehicleEndpoints], Transport] = udp_to_vehicle) -> None:
        self.agent_id, self.ep, self.started, self.timeout_s = agent_id, ep, now, timeout_s
        self.codec = MavCodec(GCS_SYSTEM_ID, LAUNCHER_COMPONENT_ID)
        self.link = transport(ep)
        self._sent_at: float | None = None
        self.acknowledged = False
        self.refused: str | None = None
        self.outcome: LandingOutcome | None = None

    def _send_land(self, now: float) -> None:
        nan = float("nan")  # PX4's "use the current value" for the position and yaw of MAV_CMD_NAV_LAND
        m = self.codec.mav.command_long_encode(
            target_system=self.ep.system_id, target_component=self.ep.component_id, command=mavlink2.MAV_CMD_NAV_LAND,
            confirmation=0, param1=0, param2=0, param3=0, param4=nan, param5=nan, param6=nan, param7=nan)
        self.link.send(self.codec.encode(m))
        self._sent_at = now

    def _finish(self, now: float, landed: bool, sentence: str) -> LandingOutcome:
        self.outcome = LandingOutcome(agent_id=self.agent_id, landed=landed, after_s=now - self.started,
                                      sentence=sentence)
        self.link.close()
        return self.outcome

    def step(self, now: float) -> LandingOutcome | None:
        """One period: read what the vehicle sent, (re)send NAV_LAND while unacknowledged; the outcome once known."""
        if self.outcome is not None:
            return None
        for data, _ in self.link.recv():
            for msg in self.codec.decode(data).messages:
                if msg.get_srcSystem() != self.ep.system_id:
                    continue
                kind = msg.get_type()
                if kind == "COMMAND_ACK" and msg.command == mavlink2.MAV_CMD_NAV_LAND:
                    if msg.result == mavlink2.MAV_RESULT_ACCEPTED:
                        self.acknowledged = True
                    elif msg.result != mavlink2.MAV_RESULT_IN_PROGRESS:
                        self.refused = mavlink2.enums["MAV_RESULT"][msg.result].name
                elif kind == "HEARTBEAT" and not msg.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED:
                    return self._finish(now, True, (
                        f"vehicle {self.agent_id} (its agent lost) landed and disarmed {now - self.started:.1f} s "
                        "after the launcher's NAV_LAND") if self.acknowledged else
                        f"vehicle {self.agent_id} (its agent lost) is disarmed already")
        if now - self.started > self.timeout_s:
            why = (f"it refused NAV_LAND ({self.refused})" if self.refused else
                   "it never acknowledged NAV_LAND" if not self.acknowledged else "it did not report disarmed")
            return self._finish(now, False, f"vehicle {self.agent_id} (its agent lost) is NOT down after "
                                            f"{self.timeout_s:.0f} s: {why}; land it from a ground station")
        if not self.acknowledged and (self._sent_at is None or now - self._sent_at >= COMMAND_RETRY_S):
            self._send_land(now)
        return None

    def close(self) -> None:
        if self.outcome is None:
            self.link.close()


class OrphanLandings:
    """Every vehicle whose agent process the launcher left dead (`children_died`'s `lost` names), landed."""

    def __init__(self, endpoints: Callable[[int], VehicleEndpoints], timeout_s: float, why_not: str | None = None,
                 transport: Callable[[VehicleEndpoints], Transport] = udp_to_vehicle) -> None:
        """`why_not`: why the launcher cannot reach the vehicles (signed links, lockstep), said once per vehicle."""
        self._endpoints, self.timeout_s, self.why_not, self._transport = endpoints, timeout_s, why_not, transport
        self._seen: set[str] = set()
        self.active: list[OrphanLanding] = []
        self.outcomes: list[LandingOutcome] = []

    def begin(self, lost: set[str], alive: set[int], now: float) -> list[str]:
        """Start landing the vehicles of agent processes left dead, but for agents `alive` again (rejoined by hand);
        a sentence per vehicle."""
        said = []
        for name in sorted(lost - self._seen):
            self._seen.add(name)
            if not name.startswith("agent"):
                continue
            for aid in id_list(name.split("-", 1)[1]):
                if aid in alive:
                    continue
                if self.why_not is not None:
                    said.append(f"vehicle {aid} (its agent lost) is not landed by the launcher: {self.why_not}; "
                                "land it from a ground station")
                    continue
                try:
                    self.active.append(OrphanLanding(aid, self._endpoints(aid), now, self.timeout_s, self._transport))
                except OSError as exc:
                    said.append(f"vehicle {aid} (its agent lost): no link to land it ({exc.strerror or exc})")
                    continue
                said.append(f"landing vehicle {aid}, whose agent is lost, over its onboard link")
        return said

    def step(self, now: float) -> list[str]:
        """One period of every landing under way; a sentence per landing that ended."""
        done = [out for out in (landing.step(now) for landing in self.active) if out is not None]
        self.active = [landing for landing in self.active if landing.outcome is None]
        self.outcomes += done
        return [out.sentence for out in done]

    def report(self) -> list[dict]:
        return [{"agent": o.agent_id, "landed": o.landed, "after_s": round(o.after_s, 2), "said": o.sentence}
                for o in self.outcomes]

    def close(self) -> None:
        for landing in self.active:
            landing.close()
