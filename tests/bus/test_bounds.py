"""What reaches a controller is physical: positions in the arena, bounded speeds and accelerations."""
import struct
from pathlib import Path

import numpy as np
import pytest

from gcs.bus.bounds import bounds_for
from gcs.bus.messages import Estimate, LeaderState, MessageError
from gcs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
B = bounds_for(load_scenario(CONFIG))


def _est(p=(4.0, 1.0, 3.0), v=(0.5, 0.0, 0.0), a=(0.0, 0.0, 0.0)) -> bytes:
    return Estimate(1, 1.0, np.array(p), np.array(v), np.array([4.0, 0.0, 0.0]), np.array(a)).encode()


def test_plausible_samples_pass():
    assert B.estimate(_est()).p_hat[0] == 4.0
    ls = LeaderState(1, 1.0, 0.0, np.array([0.0, 1.0, 3.0]), np.array([0.5, 0.0, 0.0]), np.array([0.0, -0.25, 0.0]))
    assert B.leader(ls.encode()).p[1] == 1.0


@pytest.mark.parametrize("kw, what", [
    ({"p": (1e5, 0.0, 3.0)}, "outside the arena"),
    ({"p": (0.0, 0.0, -500.0)}, "outside the arena"),
    ({"v": (0.0, 300.0, 0.0)}, "speed"),
    ({"a": (0.0, 0.0, 900.0)}, "acceleration"),
])
def test_out_of_range_estimates_are_refused(kw, what):
    with pytest.raises(MessageError, match=what):
        B.estimate(_est(**kw))


def test_a_huge_finite_number_never_decodes():
    raw = bytearray(_est())
    raw[16:24] = struct.pack("<d", 1e308)
    with pytest.raises(MessageError):
        B.estimate(bytes(raw))
