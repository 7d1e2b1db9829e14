"""Land all / Hold all: the typed command on the bus, and what an agent's sequencer does with it."""
import numpy as np
import pytest

from gcs.agent.offboard import apply_swarm_command
from gcs.agent.offboard import OffboardSequencer, Phase
from gcs.agent.vehicle_view import VehicleView
from gcs.bus.messages import MessageError, SwarmCommand
from gcs.mavlink.px4 import Px4Mode


def flying() -> OffboardSequencer:
    seq = OffboardSequencer(prestream_s=0.0, land_timeout_s=5.0, phase=Phase.FLYING)
    return seq


def test_a_command_round_trips_and_an_unknown_one_is_refused():
    cmd = SwarmCommand(SwarmCommand.LAND, 3, 12.5)
    assert SwarmCommand.decode(cmd.encode()) == cmd
    with pytest.raises(MessageError, match="unknown command 'disarm'"):
        SwarmCommand.decode(b'{"command": "disarm", "seq": 1, "t": 0.0}')
    with pytest.raises(MessageError):
        SwarmCommand.decode(b'{"command": "land", "seq": "1", "t": 0.0}')


def test_land_lands_and_hold_stops_streaming_with_the_vehicle_in_hold():
    seq = flying()
    apply_swarm_command(seq, SwarmCommand(SwarmCommand.LAND, 1, 0.0), now=10.0)
    assert seq.phase is Phase.LANDING
    seq = flying()
    apply_swarm_command(seq, SwarmCommand(SwarmCommand.HOLD, 1, 0.0), now=10.0)
    assert seq.phase is Phase.SAFETY and not seq.streaming and "hold commanded" in seq.failure
    v = VehicleView(origin_enu_m=np.zeros(3))
    v.armed, v.mode = True, Px4Mode.OFFBOARD
    (cmd,) = seq.update(10.0, v)
    assert cmd.params[1:3] == Px4Mode.HOLD.set_mode_params(True)[1:3]
    apply_swarm_command(seq, SwarmCommand(SwarmCommand.LAND, 2, 0.0), now=11.0)  # Land all after Hold all
    assert seq.phase is Phase.LANDING
    apply_swarm_command(seq, None, now=12.0)
    assert seq.phase is Phase.LANDING
