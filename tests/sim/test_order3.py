"""`gcs sim` with the order-3 observer: ahat travels the ring on the vectorised path and on emulated links, and
each agent's ahat converges to the leader's u0."""
from pathlib import Path

import numpy as np
import pytest

from gcs.scenario import load_scenario
from gcs.sim.engine import simulate

from .test_determinism import LOSSY, assert_same

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
ORDER3 = ("control.observer.order=3", "control.position_gains.feedforward=true")


def leader_accel(sc, t):
    return np.array([sc.leader.trajectory.sample(x)[2] for x in t])


@pytest.mark.parametrize("links", [(), ("links.zenoh.delay_ms=20", "links.mavlink.delay_ms=10")],
                         ids=["ideal", "emulated links"])
def test_every_agent_estimates_the_leader_acceleration(links):
    sc = load_scenario(CONFIG, (*ORDER3, *links))
    r = simulate(sc, 6.0)
    late = r.t > 4.0
    u0 = leader_accel(sc, r.t[late])
    err = np.linalg.norm(r.a_hat[late] - u0[:, None], axis=-1).max(axis=0)
    # ahat - u0 is the response of its own level to the leader's jerk: r omega^3 |(j omega + k3 H)^-1 1|
    omega, h = 0.5, sc.topology.messaging_matrix()
    predicted = omega ** 3 * np.abs(np.linalg.solve(1j * omega * np.eye(4) + sc.control.observer.k3 * h, np.ones(4)))
    if links:  # 20 ms old neighbour estimates and leader samples (extrapolated in p and v only) add some lag
        assert np.all(err < 2.0 * predicted), (err, predicted)
    else:
        np.testing.assert_allclose(err, predicted, rtol=0.01)
    obs = np.linalg.norm(r.p_hat[late] - sc.offsets - r.p0[late][:, None], axis=-1)
    assert obs.max() < (0.002 if not links else 0.02), obs.max(axis=0)


def test_order2_keeps_ahat_at_zero():
    r = simulate(load_scenario(CONFIG), 1.0)
    np.testing.assert_array_equal(r.a_hat, 0.0)


def test_order3_on_lossy_links_is_deterministic():
    sc = load_scenario(CONFIG, (*ORDER3, *LOSSY))
    assert_same(simulate(sc, 2.0), simulate(sc, 2.0))
