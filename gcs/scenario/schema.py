"""The JSON Schema (draft 2020-12) of a scenario file, built from the reference (`reference`): types, defaults,
bounds, choices, descriptions, unknown keys refused where the reader refuses them, and the keys of one
trajectory type refused with another. `gcs scenario schema` prints it; docs/scenario.schema.json is it. Pure."""
from __future__ import annotations

import json
from collections import defaultdict
from typing import Any

from .read_events import REQUIRED
from .reference import KeyRef

DRAFT = "https://json-schema.org/draft/2020-12/schema"
COMMAND = "gcs scenario schema > docs/scenario.schema.json"
SCHEMA_FILE = "docs/scenario.schema.json"
ID_KEYS = "^[0-9]+$"  # a mapping of agent ids


def _leaf(ref: KeyRef) -> dict[str, Any]:
    lim = ref.limits
    if ref.kind in ("number", "integer"):
        out: dict[str, Any] = {"type": ref.kind}
        if ref.minimum is not None:
            out["exclusiveMinimum" if ref.exclusive_minimum else "minimum"] = ref.minimum
        if ref.maximum is not None:
            out["exclusiveMaximum" if ref.exclusive_maximum else "maximum"] = ref.maximum
        return out
    if ref.kind == "string":
        out = {"type": "string", "minLength": 1}
        if ref.choices:
            out["enum"] = list(ref.choices)
        if lim.pattern:
            out["pattern"] = lim.pattern
        return out
    if ref.kind == "vector":
        item: dict[str, Any] = {"type": "number"}
        if lim.items_minimum is not None:
            item["exclusiveMinimum" if lim.items_exclusive_minimum else "minimum"] = lim.items_minimum
        return {"type": "array", "items": item, "minItems": ref.size, "maxItems": ref.size}
    if ref.kind == "matrix":
        numbers = {"type": "array", "items": {"type": "number"}}
        return {"type": "array", "items": numbers} if ref.size == 2 else numbers
    if ref.kind == "boolean":
        return {"type": "boolean"}
    if ref.kind == "path":
        return {"type": "string", "minLength": 1}
    if ref.kind == "endpoints":
        return {"type": "array", "items": {"type": "string", "pattern": "/"}}
    return dict(ref.raw.schema) if ref.raw is not None else {}


def _sentence(text: str) -> str:
    return text if text.endswith(".") else text + "."


def _described(ref: KeyRef, schema: dict[str, Any]) -> dict[str, Any]:
    words = [ref.description] if ref.description else []
    if ref.unit:
        words.append(f"Unit: {ref.unit}")
    if ref.default is REQUIRED and ref.default_text and ref.default_text != "required":
        words.append(f"Default: {ref.default_text}")
    if ref.condition is not None:
        words.append(f"Only with {ref.condition.key}: {', '.join(ref.condition.values)}")
    if ref.limits.text:
        words.append(f"Also: {ref.limits.text}")
    if words:
        schema["description"] = " ".join(_sentence(w) for w in words)
    if ref.default is not REQUIRED and ref.default is not None and ref.kind != "mapping":
        schema["default"] = ref.default
    return schema


def _nullable(schema: dict[str, Any]) -> dict[str, Any]:
    """The same, or null (which the reader reads as absent)."""
    if isinstance(schema.get("type"), str):
        return {**schema, "type": [schema["type"], "null"]}
    if list(schema) == ["anyOf"]:
        return {"anyOf": [*schema["anyOf"], {"type": "null"}]}
    return {"anyOf": [schema, {"type": "null"}]}


class _Builder:
    def __init__(self, refs: tuple[KeyRef, ...]) -> None:
        self.by_path = {r.path: r for r in refs}
        self.children: dict[str, list[KeyRef]] = defaultdict(list)
        for r in refs:
            if r.path:
                self.children[r.parent].append(r)

    def node(self, ref: KeyRef) -> dict[str, Any]:
        if ref.kind == "mapping":
            schema = self.mapping(ref)
        elif ref.kind == "list":
            schema = {"type": "array", "items": self.node(self.by_path[ref.path + "[]"])}
            if ref.limits.min_items:
                schema["minItems"] = ref.limits.min_items
        else:
            schema = _leaf(ref)
        if ref.raw is not None and ref.kind != "raw":  # another form the reader takes too
            schema = {"anyOf": [schema, dict(ref.raw.schema)]}
        if ref.nullable:
            schema = _nullable(schema)
        return _described(ref, schema)

    def mapping(self, ref: KeyRef) -> dict[str, Any]:
        keys = [c for c in self.children[ref.path] if c.key != "[]"]
        out: dict[str, Any] = {"type": "object"}
        if ref.keyed_by_id:
            out["patternProperties"] = {ID_KEYS: self.node(next(c for c in keys if c.key == "<id>"))}
        else:
            out["properties"] = {c.key: self.node(c) for c in keys}
        required = [c.key for c in keys if c.required]
        if required:
            out["required"] = required
        if ref.closed:
            out["additionalProperties"] = False
        conditions = self.conditions(ref, keys)
        if conditions:
            out["allOf"] = conditions
        return out

    def conditions(self, ref: KeyRef, keys: list[KeyRef]) -> list[dict[str, Any]]:
        """Keys read only with some values of a choice key: refused with the others, required where they must be."""
        groups: dict[tuple[str, tuple[str, ...]], list[KeyRef]] = {}
        for c in keys:
            if c.condition is not None:
                groups.setdefault((c.condition.key, c.condition.values), []).append(c)
        out = []
        for (key, values), members in groups.items():
            decider = self.by_path[f"{ref.path}.{key}" if ref.path else key]
            condition: dict[str, Any] = {"properties": {key: {"enum": list(values)}}}
            if decider.default is REQUIRED or decider.default not in values:
                condition["required"] = [key]
            rule: dict[str, Any] = {"if": condition}
            must = [c.key for c in members if c.condition is not None and c.condition.required]
            if must:
                rule["then"] = {"required": must}
            rule["else"] = {"properties": {c.key: False for c in members}}
            out.append(rule)
        return out


def scenario_schema(refs: tuple[KeyRef, ...]) -> dict[str, Any]:
    """The JSON Schema of a whole scenario file."""
    b = _Builder(refs)
    root = b.mapping(b.by_path[""])
    return {"$schema": DRAFT, "title": "Swarmlink scenario",
            "description": f"Generated by `{COMMAND}` from the scenario reader (gcs/scenario/reference.py); "
                           "see docs/scenario.md.", **root}


def schema_text(refs: tuple[KeyRef, ...]) -> str:
    return json.dumps(scenario_schema(refs), indent=2) + "\n"
