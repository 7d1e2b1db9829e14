"""The leader's path at the agents' times, as `load_run` builds it for each agent's series."""
from pathlib import Path

import numpy as np
import pytest

from gcs.report.run_data import LeaderPaths, leader_path
from gcs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def test_each_agents_path_is_the_trajectory_at_its_times_and_a_time_axis_seen_before_shares_it():
    sc = load_scenario(CONFIG)
    paths = LeaderPaths(sc)
    ticks = np.arange(0.0, 3.0, 0.01)
    late = ticks + 0.004  # another agent's ticks (gcs up: each agent has its own)
    first, again, other = paths.at(ticks), paths.at(ticks.copy()), paths.at(late)
    for t, p in ((ticks, first), (late, other)):
        np.testing.assert_array_equal(p, leader_path(sc, t))
        np.testing.assert_array_equal(p, np.array([sc.leader.trajectory.sample(x)[0] for x in t]))
    assert again is first and other is not first  # every agent of a gcs sim run ticks at the same times
    assert not np.array_equal(first, other)
    with pytest.raises(ValueError):
        first[0, 0] = 1.0  # shared by the agents: read-only
