"""An unknown key is refused with the message it always had, plus the closest known key of its mapping; reading
under `recording()` logs the reads without changing what the reader accepts or says."""
import re
from pathlib import Path

import pytest
import yaml

from gcs.scenario import ScenarioError, load_scenario, parse_scenario
from gcs.scenario.read_events import REQUIRED, Finished, Opened, Read, recording
from gcs.scenario.reader import Node, did_you_mean
from gcs.scenario.template import scenario_text
from gcs.scenario.generate import TopologyRule

ROOT = Path(__file__).resolve().parents[2]
SQUARE4 = ROOT / "configs" / "square4.yaml"


def _finish_message(data: dict, read: tuple[str, ...]) -> str:
    n = Node(data, "x", "f.yaml")
    for key in read:
        n.raw(key, None)
    with pytest.raises(ScenarioError) as err:
        n.finish()
    return str(err.value)


def test_the_message_keeps_its_shape_and_names_the_closest_known_key():
    assert _finish_message({"alpha": 1, "bta": 2}, ("alpha", "beta")) == \
        "f.yaml: x: unknown key(s) ['bta'] (known here: alpha, beta) (did you mean beta?)"


def test_no_suggestion_when_nothing_is_close():
    assert _finish_message({"alpha": 1, "zzz": 2}, ("alpha",)) == \
        "f.yaml: x: unknown key(s) ['zzz'] (known here: alpha)"


def test_several_unknown_keys_each_get_theirs():
    assert _finish_message({"alpah": 1, "bta": 2, "zzz": 3}, ("alpha", "beta")).endswith(
        "unknown key(s) ['alpah', 'bta', 'zzz'] (known here: alpha, beta) (did you mean alpha for alpah, beta for bta?)")
    assert did_you_mean([], ["alpha"]) == "" and did_you_mean(["x"], []) == ""


def test_a_scenario_typo_names_file_section_and_the_key_meant(tmp_path):
    raw = yaml.safe_load(SQUARE4.read_text())
    raw["control"]["obsever"] = raw["control"].pop("observer")
    path = tmp_path / "x.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    msg = str(err.value)
    assert re.match(rf"{re.escape(str(path))}:\d+:3: control: unknown key\(s\) \['obsever'\] \(known here: ", msg), msg
    assert msg.endswith(" (did you mean observer?)"), msg


def test_an_override_typo_gets_the_suggestion_too():
    with pytest.raises(ScenarioError, match=r"control\.observer: unknown key\(s\) \['kk1'\] .*\(did you mean k1\?\)"):
        load_scenario(SQUARE4, ["control.observer.kk1=3"])


def test_recording_logs_opened_mappings_reads_and_finishes():
    with recording() as log:
        n = Node({"a": 1.5, "sub": {"b": "x"}}, "top", "f.yaml")
        n.number("a", positive=True)
        s = n.node("sub")
        s.string("b", choices=("x", "y"))
        n.integer("c", 3, min_value=1, max_value=9)
        s.finish()
        n.finish()
    assert log[0] == Opened(mapping=0, path="top", keys=("a", "sub"))
    assert log[1] == Read(mapping=0, key="a", kind="number", default=REQUIRED, present=True, value=1.5, positive=True)
    assert [e.kind for e in log if isinstance(e, Read)] == ["number", "mapping", "string", "integer"]
    assert log[3] == Opened(mapping=3, path="top.sub", keys=("b",))
    assert log[4] == Read(mapping=3, key="b", kind="string", default=REQUIRED, present=True, value="x",
                          choices=("x", "y"))
    assert log[5] == Read(mapping=0, key="c", kind="integer", default=3, present=False, value=None, minimum=1,
                          maximum=9)
    assert [e.mapping for e in log if isinstance(e, Finished)] == [3, 0]
    assert Node({}, "", "f.yaml")._log is None  # nothing is logged outside recording()


def test_a_key_marked_read_by_hand_is_logged_as_touched():
    with recording() as log:
        n = Node({}, "v", "f.yaml")
        n.used.add("optional_m")
        n.finish()
    assert Read(mapping=0, key="optional_m", kind="touched", default=REQUIRED, present=False, value=None) in log


def test_recording_changes_neither_results_nor_errors():
    raw = yaml.safe_load(SQUARE4.read_text())
    plain = parse_scenario(raw, "square4")
    with recording():
        recorded = parse_scenario(raw, "square4")
    assert (recorded.control, recorded.mavlink, recorded.links, recorded.ids) == \
        (plain.control, plain.mavlink, plain.links, plain.ids)
    raw["vehicle"]["mass_kg"] = -1
    with pytest.raises(ScenarioError) as outside:
        parse_scenario(raw, "square4")
    with recording(), pytest.raises(ScenarioError) as inside:
        parse_scenario(raw, "square4")
    assert str(inside.value) == str(outside.value)


def test_a_generated_scenario_names_the_schema_on_its_first_line(tmp_path):
    text = scenario_text("gen", 4, "circle", 4.0, TopologyRule("ring"), "scenario new")
    assert text.splitlines()[0] == "# yaml-language-server: $schema=../docs/scenario.schema.json"
    assert (ROOT / "configs" / "../docs/scenario.schema.json").resolve().is_file()
    path = tmp_path / "gen.yaml"
    path.write_text(text)
    assert load_scenario(path).n == 4
    other = scenario_text("gen", 4, "circle", 4.0, TopologyRule("ring"), "scenario new", schema_ref="s.json")
    assert other.splitlines()[0] == "# yaml-language-server: $schema=s.json"
