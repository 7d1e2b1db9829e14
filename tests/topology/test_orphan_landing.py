"""The launcher lands the vehicle of an agent lost in flight: NAV_LAND until acknowledged, then the vehicle's
HEARTBEAT until disarmed; a vehicle that never answers is reported as not down. A real simvehicle, in-process."""
from __future__ import annotations

from gcs.mavlink.px4 import Px4Mode, mavlink2
from gcs.topology.orphan_landing import OrphanLanding

from tests.simvehicle.inproc import InProcessVehicle

WAKE_S = 0.005


class Wire:
    """The launcher's end of a link to an in-process vehicle."""

    def __init__(self, v: InProcessVehicle) -> None:
        self.v, self.closed = v, False

    def send(self, data: bytes) -> None:
        self.v.transport.deliver(data)

    def recv(self) -> list:
        return [(d, None) for d in self.v.transport.take_sent()]

    def close(self) -> None:
        self.closed = True


def _airborne() -> InProcessVehicle:
    v = InProcessVehicle(agent=2)
    v.send(v.mav.command_long_encode(2, 1, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))
    v.run(0.1)
    v.send(v.mav.command_long_encode(2, 1, mavlink2.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 0))
    v.run(6.0)
    assert v.vehicle.fsm.armed and v.vehicle.body.p[2] > 2.0
    return v


def _fly(v: InProcessVehicle, landing: OrphanLanding, seconds: float):
    for _ in range(round(seconds / WAKE_S)):
        v.t += WAKE_S
        v.host.tick(v.t)
        out = landing.step(v.t)
        if out is not None:
            return out
    return None


def test_the_lost_agents_vehicle_is_landed_and_disarmed():
    v = _airborne()
    wire = Wire(v)
    landing = OrphanLanding(2, v.vehicle.endpoints, v.t, timeout_s=30.0, transport=lambda _ep: wire)
    out = _fly(v, landing, 30.0)
    assert out is not None and out.landed and "landed and disarmed" in out.sentence, out
    assert not v.vehicle.fsm.armed and v.vehicle.body.p[2] < 0.05 and wire.closed
    assert landing.acknowledged and 2.0 < out.after_s < 25.0


def test_a_vehicle_that_never_answers_is_reported_not_down():
    v = _airborne()

    class Silent(Wire):
        def send(self, data: bytes) -> None:  # the link is cut: nothing reaches the vehicle
            pass

        def recv(self) -> list:
            self.v.transport.take_sent()
            return []

    landing = OrphanLanding(2, v.vehicle.endpoints, v.t, timeout_s=3.0, transport=lambda _ep: Silent(v))
    out = _fly(v, landing, 5.0)
    assert out is not None and not out.landed and "never acknowledged NAV_LAND" in out.sentence
    assert v.vehicle.fsm.armed and v.vehicle.fsm.mode is not Px4Mode.LAND


def test_the_vehicles_of_processes_left_dead_are_landed_but_not_those_rejoined():
    from gcs.topology.orphan_landing import OrphanLandings
    v = _airborne()
    wires = []

    def link(ep):
        wires.append(ep.system_id)
        return Wire(v)

    landings = OrphanLandings(lambda aid: v.vehicle.endpoints if aid == 2 else None, 20.0, transport=link)
    said = landings.begin({"agent-2", "agents-5-6", "leader"}, alive={5, 6}, now=v.t)
    assert said == ["landing vehicle 2, whose agent is lost, over its onboard link"] and wires == [2]
    assert landings.begin({"agent-2"}, alive=set(), now=v.t) == []  # once
    refused = OrphanLandings(lambda aid: v.vehicle.endpoints, 20.0, why_not="its links are signed (mavlink.signing)")
    assert "not landed by the launcher: its links are signed" in refused.begin({"agent-2"}, set(), v.t)[0]
