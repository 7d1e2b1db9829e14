"""The launcher's command lines (pure): one process per vehicle for small swarms, hosts for large ones."""
from pathlib import Path

import pytest

from gcs.supervisor import crowding, host_groups, swarm_commands, vehicle_groups


@pytest.mark.parametrize("n, per, sizes", [
    (4, None, [1, 1, 1, 1]),  # the paper's four: one each, as PX4 SITL
    (5, None, [5]),
    (32, None, [32]),
    (64, None, [32, 32]),
    (40, None, [20, 20]),
    (10, 4, [4, 4, 2]),
    (3, 8, [3]),
])
def test_vehicle_groups(n, per, sizes):
    ids = tuple(range(1, n + 1))
    groups = vehicle_groups(ids, per)
    assert [len(g) for g in groups] == sizes
    assert tuple(i for g in groups for i in g) == ids


def test_hosts_get_one_command_each_with_their_ids():
    ids = (1, 2, 3, 5, 6)
    out = swarm_commands("s.yaml", ("a.b=1",), ids, Path("run"), vehicles=[(1, 2, 3), (5, 6)])
    vehicles = [c for c in out if c.role == "vehicle"]
    assert [c.name for c in vehicles] == ["vehicles-1-3", "vehicles-5-6"]
    assert vehicles[0].argv[-6:] == ("--ids", "1-3", "--run-dir", "run", "--set", "a.b=1")  # its flight logs go there
    assert sum(c.role == "agent" for c in out) == 5
    odd = swarm_commands("s.yaml", (), (1, 3, 4), Path("run"), vehicles=[(1, 3, 4)])
    assert "1,3-4" in next(c for c in odd if c.role == "vehicle").argv  # id_list reads it back as 1, 3, 4
    single = swarm_commands("s.yaml", (), (1, 2), Path("run"))
    assert [c.name for c in single if c.role == "vehicle"] == ["vehicle-1", "vehicle-2"]


@pytest.mark.parametrize("n, per, cores, crowded", [
    (8, 1, 2, False),  # measured: 8 one-agent processes keep real time on 2 cores
    (12, 1, 2, True),  # 12 barely (a state age p99 of 0.2 s)
    (32, 1, 2, True),
    (32, 32, 2, False),  # hosted: one process
    (32, 1, 8, False),
])
def test_a_swarm_of_too_many_agent_processes_is_told_how_to_host_them(n, per, cores, crowded):
    said = crowding(n, per, cores)
    assert (said is not None) is crowded
    if crowded:
        assert f"{n} agent processes on {cores} cores" in said and "sim.agents_per_process=" in said
        assert "--lockstep" in said


# -- gcs up --only: one machine's part of the swarm ------------------------------------------------------------
from gcs.errors import InputError  # noqa: E402
from gcs.supervisor import Parts  # noqa: E402

IDS4 = (1, 2, 3, 4)


@pytest.mark.parametrize("text, leader, agents, coordinator", [
    ("leader,agents=1-2", True, (1, 2), True),  # the leader's part coordinates
    ("agents=3-4", False, (3, 4), False),
    ("agents=1,3-4", False, (1, 3, 4), False),  # ids after agents= run on past the commas
    ("coordinator", False, (), True),
    ("agents=4, leader", True, (4,), True),
])
def test_parts_parse(text, leader, agents, coordinator):
    p = Parts.parse(text, IDS4)
    assert (p.leader, p.agents, p.coordinator, p.whole) == (leader, agents, coordinator, False)
    assert p.agent_ids(IDS4) == agents


@pytest.mark.parametrize("text, words", [
    ("agents=5", "no agent with id 5"),
    ("agent=1", "write agents=IDS"),
    ("vehicles", "unknown part 'vehicles'"),
    ("", "nothing to run"),
    ("agents=x", "agents=x"),
])
def test_parts_parse_refuses_with_a_sentence(text, words):
    with pytest.raises(InputError, match=words):
        Parts.parse(text, IDS4)


def test_external_vehicles_start_no_simvehicle_and_a_part_without_the_leader_starts_none():
    out = swarm_commands("s.yaml", (), (3, 4), Path("run"), vehicles=[], all_ids=IDS4, leader=False)
    assert {c.role for c in out} == {"agent"}
    assert [c.name for c in out] == ["agent-3", "agent-4"]


@pytest.mark.parametrize("n, sizes", [(4, [1, 1, 1, 1]), (5, [5]), (32, [32]), (40, [20, 20])])
def test_agents_are_hosted_like_the_vehicles_by_default(n, sizes):
    """sim.agents_per_process: auto: a hand-written 32-agent scenario is hosted without being told to."""
    ids = tuple(range(1, n + 1))
    out = swarm_commands("s.yaml", (), ids, Path("run"), vehicles=[], agents_per_process=None)
    agents = [c for c in out if c.role == "agent"]
    assert [len(g) for g in host_groups(ids, None)] == sizes and len(agents) == len(sizes)
    assert all(("--ids" in c.argv) == (len(g) > 1) for c, g in zip(agents, host_groups(ids, None)))
    assert crowding(n, None, 2) is None  # nothing to warn about: the launcher chose


@pytest.mark.parametrize("n, sizes", [(1, [1]), (4, [4]), (40, [20, 20])])
def test_in_lockstep_auto_hosts_even_a_small_swarm_in_as_few_processes_as_hold_it(n, sizes):
    """Every lockstep member costs each round of the clock: square4's four agents are one member, not four."""
    ids = tuple(range(1, n + 1))
    assert [len(g) for g in host_groups(ids, None, lockstep=True)] == sizes
    assert [len(g) for g in host_groups(ids, 1, lockstep=True)] == [1] * n  # asked for: as asked
    out = swarm_commands("s.yaml", (), ids, Path("run"), vehicles=host_groups(ids, None, lockstep=True),
                         agents_per_process=None, lockstep=True)
    assert [c.role for c in out].count("agent") == len(sizes) == [c.role for c in out].count("vehicle")
