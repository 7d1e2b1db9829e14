"""The JSON Schema of a scenario (`gcs scenario schema`, docs/scenario.schema.json) is built from the reference:
every bundled scenario fits it, unknown keys and keys of another form do not, and the file is up to date."""
import copy
import json
import re
from pathlib import Path

import pytest
import yaml

from gcs.scenario.reference import scenario_reference
from gcs.scenario.samples import samples
from gcs.scenario.schema import DRAFT, scenario_schema, schema_text
from gcs.scenario.template import SCHEMA_REF

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_FILE = ROOT / "docs" / "scenario.schema.json"
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))  # configs/topologies/ holds topology documents, not scenarios


@pytest.fixture(scope="module")
def reference():
    return scenario_reference()


@pytest.fixture(scope="module")
def schema(reference):
    return scenario_schema(reference)


def _as_json(value):
    """A YAML document as a JSON Schema validator sees it (mapping keys are strings)."""
    return json.loads(json.dumps(value))


def _alternatives(schema: dict) -> list[dict]:
    out = [schema]
    for key in ("anyOf", "oneOf"):
        for alt in schema.get(key, []):
            out += _alternatives(alt)
    return out


def _sub(schema: dict, key: str) -> dict | None:
    """The schema of one key of a mapping (None: the schema refuses the key)."""
    for alt in _alternatives(schema):
        if key in alt.get("properties", {}):
            return alt["properties"][key]
        for pattern, sub in alt.get("patternProperties", {}).items():
            if re.search(pattern, key):
                return sub
    return None


def unknown_paths(value, schema: dict, path: str = "") -> list[str]:
    """The key paths of a document that the schema has no place for."""
    out = []
    if isinstance(value, dict):
        for key, sub in value.items():
            where = f"{path}.{key}" if path else str(key)
            inner = _sub(schema, str(key))
            if inner is None:
                out.append(where)
            else:
                out += unknown_paths(sub, inner, where)
    elif isinstance(value, list):
        items = next((alt["items"] for alt in _alternatives(schema) if isinstance(alt.get("items"), dict)), None)
        for k, item in enumerate(value):
            if isinstance(item, (dict, list)):
                out += unknown_paths(item, items, f"{path}[{k}]") if items is not None else [f"{path}[{k}]"]
    return out


def test_docs_schema_is_what_the_reader_reads_today(reference, schema):
    assert SCHEMA_FILE.read_text() == schema_text(reference), \
        "docs/scenario.schema.json is out of date: gcs scenario schema > docs/scenario.schema.json"
    assert schema["$schema"] == DRAFT == "https://json-schema.org/draft/2020-12/schema"


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
def test_every_key_of_a_bundled_scenario_has_its_place_in_the_schema(schema, config):
    assert unknown_paths(yaml.safe_load(config.read_text()), schema) == []


@pytest.mark.parametrize("sample", samples(), ids=lambda s: s.name)
def test_every_key_of_the_samples_has_its_place_in_the_schema(schema, sample):
    assert unknown_paths(_as_json(sample.document), schema) == []


def test_unknown_keys_have_no_place(schema):
    raw = yaml.safe_load((ROOT / "configs" / "square4.yaml").read_text())
    raw["control"]["obsever"] = {"k1": 1}
    raw["agents"][0]["vehicle"] = {"mas_kg": 1}
    raw["links"] = {"agents": {2: {"mavlnk": {}}}}
    raw["colour"] = "red"
    assert sorted(unknown_paths(_as_json(raw), schema)) == ["agents[0].vehicle.mas_kg", "colour", "control.obsever",
                                                            "links.agents.2.mavlnk"]


def test_sections_that_refuse_unknown_keys_say_so(schema):
    assert schema["additionalProperties"] is False and "name" in schema["required"]
    control = schema["properties"]["control"]
    assert control["additionalProperties"] is False and control["type"] == ["object", "null"]
    assert schema["properties"]["topology_schedule"]["items"]["additionalProperties"] is False
    port = schema["properties"]["mavlink"]["properties"]["relay_base_port"]
    assert (port["type"], port["minimum"], port["maximum"], port["default"]) == ("integer", 1024, 65535, 15540)
    assert "Unit: m." in schema["properties"]["safety"]["properties"]["min_separation_m"]["description"]


def test_the_template_names_the_shipped_schema():
    assert (ROOT / "configs" / SCHEMA_REF).resolve() == SCHEMA_FILE


def _validator():
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed (it is not a dependency)")
    schema = json.loads(SCHEMA_FILE.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@pytest.mark.parametrize("config", CONFIGS, ids=lambda p: p.name)
def test_every_bundled_scenario_is_valid_against_the_schema(config):
    validator = _validator()
    errors = [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(_as_json(
        yaml.safe_load(config.read_text())))]
    assert errors == []


def test_the_samples_are_valid_against_the_schema():
    validator = _validator()
    for sample in samples():
        assert list(validator.iter_errors(_as_json(sample.document))) == [], sample.name


@pytest.mark.parametrize("mutate", [
    lambda r: r["control"].update(obsever={}),
    lambda r: r["leader"].update(trajectory={"type": "hold", "position_m": [0, 0, 3], "radius_m": 1}),
    lambda r: r["leader"].update(trajectory={"type": "hold"}),
    lambda r: r["topology"].update(k=2),
    lambda r: r.setdefault("mavlink", {}).update(relay_base_port=80),
    lambda r: r.setdefault("links", {}).update(mavlink={"loss": 1.5}),
    lambda r: r.pop("agents"),
], ids=["unknown key", "a circle's key on a hold", "hold without position", "k without generate", "port", "loss",
        "no agents"])
def test_the_schema_refuses_what_the_reader_refuses(mutate):
    validator = _validator()
    raw = copy.deepcopy(yaml.safe_load((ROOT / "configs" / "square4.yaml").read_text()))
    mutate(raw)
    assert list(validator.iter_errors(_as_json(raw))) != []


def test_gcs_scenario_schema_prints_the_file(capsys):
    from gcs.cli import main

    assert main(["scenario", "schema"]) == 0
    assert capsys.readouterr().out == SCHEMA_FILE.read_text()
