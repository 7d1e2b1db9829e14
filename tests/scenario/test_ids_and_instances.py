"""Agent ids are system ids in any order; instances and per-agent ports move the endpoints."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from gcs.scenario import load_scenario
from gcs.scenario.loader import check_flyable
from gcs.scenario.model import ScenarioError

ROOT = Path(__file__).resolve().parents[2]


def _write(tmp_path: Path, mutate) -> Path:
    raw = yaml.safe_load((ROOT / "configs" / "square4.yaml").read_text())
    mutate(raw)
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_sysids_in_any_order_map_to_instances_by_position() -> None:
    s = load_scenario(ROOT / "configs" / "square4-sysids.yaml")
    assert s.ids == (11, 12, 14, 13)
    ep = s.endpoints(14)
    assert (ep.system_id, ep.instance, ep.vehicle_port, ep.gcs_port) == (14, 2, 14582, 14542)
    assert s.topology.ids == (11, 12, 14, 13) and s.topology.pin(11) == 1.0
    check_flyable(s)


def test_duplicate_ids_and_ids_above_254_are_refused(tmp_path) -> None:
    with pytest.raises(ScenarioError, match=r"agents\[1\]\.id: agent id 1 is used twice"):
        load_scenario(_write(tmp_path, lambda r: r["agents"][1].update(id=1)))
    s = load_scenario(_write(tmp_path, lambda r: r["agents"][3].update(id=300)))
    with pytest.raises(ScenarioError, match="not MAVLink system ids"):
        check_flyable(s)


def test_instance_and_per_agent_ports(tmp_path) -> None:
    s = load_scenario(ROOT / "configs" / "square4.yaml", ["instance=2", "agents.1.mavlink.vehicle_port=20000"])
    assert s.swarm_instance == 2 and s.zenoh.launcher_port == 7647 and s.mavlink.gcs_link_remote_port == 14750
    assert s.endpoints(1).vehicle_port == 14780 and s.endpoints(2).vehicle_port == 20200 and s.gcs_link_port(4) == 18773
    s = load_scenario(ROOT / "configs" / "square4.yaml", ["agents.1.mavlink.vehicle_port=14580"])
    with pytest.raises(ScenarioError, match="UDP port 14580 is both"):
        check_flyable(s)


@pytest.mark.parametrize("ids, text", [((1,), "1"), ((1, 2, 3, 5), "1-3,5"), ((3, 1, 2), "3,1-2"),
                                       ((2, 4, 6), "2,4,6"), (tuple(range(33, 65)), "33-64")])
def test_id_text_writes_what_id_list_reads_back_in_the_same_order(ids, text) -> None:
    from gcs.scenario.ids import id_list, id_text
    assert id_text(ids) == text
    assert id_list(text) == ids
