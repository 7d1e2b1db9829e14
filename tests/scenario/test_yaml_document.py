"""The scenario reader's YAML walk gives what `yaml.safe_load` gives, and where each key path starts."""
import math
from pathlib import Path

import pytest
import yaml

from gcs.scenario.model import ScenarioError
from gcs.scenario.yaml_document import read_document

CONFIGS = sorted((Path(__file__).resolve().parents[2] / "configs").glob("*.yaml"))

SCALARS = """
hex: 0x1F
underscored: 1_000
octal: 017
sexagesimal: 1:30
zero: 0
minus_zero: -0
negative: -12
plus: +12
leading_zeros: 00
inf: .inf
minus_inf: -.inf
nan: .NaN
exponent: 1.5e+3
float_underscored: 1_0.5
float_sexagesimal: 190:20:30.15
decimals: [1, -1, 0.5, -0.5, 1e3, 1.0e3, 3., .5]
yes: yes
off: off
null: ~
empty:
date: 2001-12-14
quoted: '123'
explicit: !!str 12
binary: !!binary aGVsbG8=
set: !!set {a, b}
3: an int key
1.5: a float key
base: &base {x: 1, y: 2}
merged: &merged {<<: *base, y: 3}
aliased: [*base, *base]
merged_again: [*merged, *merged]
deeper: {<<: *merged, z: 4}
"""


def same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize("text", [SCALARS] + [p.read_text() for p in CONFIGS], ids=["scalars"] + [p.name for p in CONFIGS])
def test_the_value_is_what_safe_load_gives_every_type_alike(text):
    value, _ = read_document(text, "f.yaml")
    expected = yaml.safe_load(text)
    assert same(value, expected)
    if text is SCALARS:  # the plain forms, read directly, are the types PyYAML gives
        assert [type(value[k]) for k in ("zero", "negative", "exponent", "hex", "octal")] == [int, int, float, int, int]
        assert value["octal"] == 15 and value["hex"] == 31 and value["sexagesimal"] == 90


def test_positions_are_one_based_line_and_column_of_every_key_path():
    _, positions = read_document("a:\n  b: [1, 2]\n  c:\n    - {d: 1}\n", "f.yaml")
    assert positions == {"a": (1, 1), "a.b": (2, 3), "a.b[0]": (2, 7), "a.b[1]": (2, 10), "a.c": (3, 3),
                         "a.c[0]": (4, 7), "a.c[0].d": (4, 8)}


@pytest.mark.parametrize("text, message", [
    ("a: 1\nb: 2\na: 3\n", "f.yaml:3:1: a: given twice (first on line 1): remove one"),
    ("a: &x [*x]\n", "f.yaml:1:4: a[0]: an alias refers back into itself"),
    ("a:\n  ? [1, 2]\n  : 3\n", "f.yaml:2:5: a: a key must be a plain value, not a list or mapping"),
])
def test_what_a_scenario_cannot_hold_is_refused_at_its_line(text, message):
    with pytest.raises(ScenarioError) as refused:
        read_document(text, "f.yaml")
    assert str(refused.value).startswith(message)


def test_text_that_is_not_yaml_is_yamls_error():
    with pytest.raises(yaml.YAMLError):
        read_document("a: [1, 2\n", "f.yaml")
    assert read_document("", "f.yaml") == (None, {})


def test_an_alias_is_its_anchors_object_as_safe_load_makes_it():
    """So an override of the anchored value (`gcs up --set base.k=2`) reaches every alias of it, as before."""
    value, positions = read_document("base: &b {k: [1]}\nother: *b\nlist: [*b]\n", "f.yaml")
    assert value["other"] is value["base"] and value["list"][0] is value["base"]
    assert positions["other.k"] == (1, 11) and positions["list[0].k[0]"] == (1, 15)  # the anchor's lines


@pytest.mark.parametrize("text, message", [
    ("a: 0x_\n", "f.yaml:1:4: a: not a valid int: '0x_'"),
    ("a:\n  b: 2001-02-30\n", "f.yaml:2:6: a.b: not a valid timestamp: '2001-02-30'"),
    ("a: [1, !!int foo]\n", "f.yaml:1:8: a[1]: not a valid int: 'foo'"),
    ("a: " + "1" * 5000 + "\n", "f.yaml:1:4: a: not a valid int: '1111"),
    ("[" * 700 + "]" * 700, "f.yaml: nested too deeply to read"),  # past Python's recursion, within libyaml
])
def test_a_value_pyyaml_cannot_read_is_refused_at_its_line(text, message):
    with pytest.raises(ScenarioError) as refused:
        read_document(text, "f.yaml")
    assert str(refused.value).startswith(message)
