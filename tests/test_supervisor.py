"""The launcher's command lines (pure): one process per vehicle for small swarms, hosts for large ones."""
from pathlib import Path

import pytest

from gcs.runtime import cpu_plan
from gcs.scenario.model import SimSpec
from gcs.supervisor import placement, swarm_commands, vehicle_groups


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
    assert vehicles[0].argv[-4:] == ("--ids", "1-3", "--set", "a.b=1")
    assert sum(c.role == "agent" for c in out) == 5
    odd = swarm_commands("s.yaml", (), (1, 3, 4), Path("run"), vehicles=[(1, 3, 4)])
    assert "1,3,4" in next(c for c in odd if c.role == "vehicle").argv
    single = swarm_commands("s.yaml", (), (1, 2), Path("run"))
    assert [c.name for c in single if c.role == "vehicle"] == ["vehicle-1", "vehicle-2"]


@pytest.mark.parametrize("hosts, cpus, control, shared", [
    (1, {0, 1}, (0,), {1}),  # this machine: the agents' loop on one core, the swarm's rest on the other
    (2, {0, 1, 2, 3}, (0, 1), {2, 3}),
    (1, {2, 5, 7}, (2,), {5, 7}),  # the CPUs this process may use, not 0..n-1
])
def test_cpu_plan_gives_each_agent_host_a_cpu_and_keeps_one_for_the_rest(hosts, cpus, control, shared):
    plan = cpu_plan(hosts, cpus)
    assert plan is not None and plan.control == control and plan.shared == frozenset(shared)


@pytest.mark.parametrize("hosts, cpus", [(2, {0, 1}), (1, {0}), (0, {0, 1}), (1, set())])
def test_cpu_plan_leaves_placement_to_the_kernel_without_a_cpu_to_spare(hosts, cpus):
    assert cpu_plan(hosts, cpus) is None


def test_placement_only_for_hosted_agents_in_real_time_unless_off():
    cpus = {0, 1}
    assert placement(SimSpec(agents_per_process=32), 32, cpus) == cpu_plan(1, cpus)
    assert placement(SimSpec(agents_per_process=16), 32, cpus) is None  # two hosts: no CPU left on 2
    assert placement(SimSpec(agents_per_process=16), 32, range(4)) == cpu_plan(2, range(4))
    assert placement(SimSpec(), 4, range(8)) is None  # one process per agent: the kernel places them
    assert placement(SimSpec(agents_per_process=32, lockstep=True), 32, cpus) is None
    assert placement(SimSpec(agents_per_process=32, cpu_affinity="off"), 32, cpus) is None


def test_each_agent_host_is_given_its_cpu_on_its_command_line():
    out = swarm_commands("s.yaml", (), tuple(range(1, 9)), Path("run"), agents_per_process=4, control_cpus=(0, 1))
    agents = [c for c in out if c.role == "agent"]
    assert [c.argv[c.argv.index("--control-cpu") + 1] for c in agents] == ["0", "1"]
    assert all("--control-cpu" not in c.argv for c in swarm_commands("s.yaml", (), (1, 2), Path("run")))
