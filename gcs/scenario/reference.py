"""The scenario reference, recorded from the readers themselves: they read the samples (and configs/*.yaml)
under `read_events.recording()`, each read is placed at its key path (`agents[].vehicle.mass_kg`: `[]` each item
of a list, `<id>` any agent id) and the reads of one path merge into one `KeyRef`: type, default, unit, range
or choices, when it is read and a one-line description. docs/scenario.md (`reference_doc`) and the JSON
Schema (`schema`) are rendered from these, so neither can drift from the reader. `python -m
gcs.scenario.reference_cli` rewrites both."""
from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from . import reference_notes as notes
from .loader import parse_scenario
from .read_events import REQUIRED, Event, Finished, Opened, Read, recording
from .samples import samples

CONFIGS = Path(__file__).resolve().parents[2] / "configs"  # the bundled scenarios, where this is a checkout
DOCS = Path(__file__).resolve().parents[2] / "docs"
TYPED_KINDS = ("number", "integer", "string", "vector", "boolean", "path", "endpoints", "matrix")


class ReferenceError(Exception):
    """The readers read something the reference cannot describe; the message says what to add where."""


@dataclass(frozen=True, kw_only=True)
class Condition:
    key: str  # the choice key of the same mapping that decides ("type")
    values: tuple[str, ...]  # the values with which the key is read
    required: bool  # and must be given with them


@dataclass(frozen=True, kw_only=True)
class KeyRef:
    """One key a reader reads, with everything the reads say about it."""

    path: str
    parent: str  # the path of what holds it ("" the top level; the list, for a list's items)
    key: str  # the last part of the path ("[]" for a list's items)
    kind: str  # a TYPED_KINDS one, mapping, list, or raw (taken as it is: notes.RAW_TYPES)
    type_text: str
    required: bool
    default: Any  # REQUIRED where there is no fixed default (see default_text)
    default_text: str
    nullable: bool  # null reads as absent
    unit: str
    minimum: float | None = None
    exclusive_minimum: bool = False
    maximum: float | None = None
    exclusive_maximum: bool = False
    choices: tuple[Any, ...] | None = None
    size: int | None = None  # vector: its length; matrix: its dimensions
    limits: notes.Limits = field(default_factory=notes.Limits)
    condition: Condition | None = None
    closed: bool = False  # a mapping whose unknown keys are refused
    keyed_by_id: bool = False  # a mapping of agent ids
    range_text: str = ""
    description: str = ""
    raw: notes.RawType | None = None


@dataclass(frozen=True, kw_only=True)
class Run:
    source: str  # what was read: a sample's name or a config file
    log: tuple[Event, ...]


def recorded_run(document: Any, source: str) -> Run:
    with recording() as log:
        parse_scenario(document, source)
    return Run(source=source, log=tuple(log))


def recorded_runs(configs: Path | None = CONFIGS) -> tuple[Run, ...]:
    """The samples' runs first (their defaults are the readers' own), then the bundled scenarios'."""
    runs = [recorded_run(s.document, f"sample {s.name}") for s in samples()]
    if configs is not None and configs.is_dir():
        runs += [recorded_run(yaml.safe_load(p.read_text()), str(p.relative_to(configs.parent)))
                 for p in sorted(configs.glob("*.yaml"))]
    return tuple(runs)


def normalized(path: str) -> str:
    """agents[3].vehicle -> agents[].vehicle; links.agents.2.mavlink -> links.agents.<id>.mavlink."""
    path = re.sub(r"\[\d+\]", "[]", path)
    return ".".join("<id>" if part.isdigit() else part for part in path.split(".")) if path else ""


def _join(path: str, key: Any) -> str:
    return f"{path}.{key}" if path else str(key)


def _key_name(key: Any) -> str:
    return "<id>" if isinstance(key, int) or str(key).isdigit() else str(key)


@dataclass
class _Gathered:
    """The reads of every run, placed at their paths (first seen first)."""

    reads: dict[str, list[tuple[tuple[int, int], Read]]] = field(default_factory=dict)
    parents: dict[str, str] = field(default_factory=dict)
    instances: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # a mapping's path -> its instances
    closed: set[str] = field(default_factory=set)

    def entry(self, path: str, parent: str) -> list:
        """The reads placed at a path so far (a new, empty entry the first time)."""
        self.parents.setdefault(path, parent)
        return self.reads.setdefault(path, [])


def _gather(runs: tuple[Run, ...]) -> _Gathered:
    """Each read at its path; a list the reader reads as a mapping of its indices (`{"0": ...}`) as the list's items."""
    g = _Gathered()
    for number, run in enumerate(runs):
        opened = {e.mapping: e for e in run.log if isinstance(e, Opened)}
        lists = {_join(opened[e.mapping].path, e.key): e.value for e in run.log
                 if isinstance(e, Read) and e.kind == "raw" and isinstance(e.value, list)}
        holders: dict[int, str] = {}  # a list read as a mapping of its indices -> the list's path
        for e in run.log:
            if isinstance(e, Opened):
                items = lists.get(e.path)
                if items is not None and e.keys == tuple(str(i) for i in range(len(items))):
                    holders[e.mapping] = normalized(e.path)
                    g.entry(holders[e.mapping] + "[]", holders[e.mapping])
                    continue
                path = normalized(e.path)
                if path.endswith("[]"):
                    g.entry(path, path[:-2])
                g.instances.setdefault(path, []).append((number, e.mapping))
            elif isinstance(e, Finished) and e.mapping not in holders:
                g.closed.add(normalized(opened[e.mapping].path))
            elif isinstance(e, Read):
                if e.mapping in holders:
                    g.entry(holders[e.mapping] + "[]", holders[e.mapping]).append(((number, e.mapping), e))
                else:
                    section = normalized(opened[e.mapping].path)
                    g.entry(_join(section, _key_name(e.key)), section).append(((number, e.mapping), e))
    return g


def clean(value: Any) -> Any:
    """A default as JSON: tuples as lists, numpy numbers as floats, floats to 12 significant digits."""
    if isinstance(value, (list, tuple)):
        return [clean(v) for v in value]
    if isinstance(value, dict):
        return {str(k): clean(v) for k, v in value.items()}
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    return float(f"{float(value):.12g}")


def _value_of(read: Read) -> Any:
    return read.value if read.present else (None if read.default is REQUIRED else read.default)


def _condition(g: _Gathered, path: str, parent: str) -> Condition | None:
    """The choice key of the same mapping whose values say when this key is read, where one does: the key is
    read in every instance with those values and in none with another."""
    everywhere = set(g.instances.get(parent, ()))
    read_in = {i for i, _ in g.reads[path]}
    if not everywhere or read_in == everywhere:
        return None
    for other, reads in g.reads.items():
        choices = next((r.choices for _, r in reads if r.kind == "string" and r.choices), None)
        if g.parents[other] != parent or other == path or choices is None:
            continue
        key = other.rsplit(".", 1)[-1]
        value = _choice_values(g, parent, key)
        if not all(value.get(i) is not None for i in read_in):
            continue
        values = {value[i] for i in read_in}
        if all(i in read_in for i, v in value.items() if v in values) and any(v not in values for v in value.values()):
            required = all(r.default is REQUIRED and r.kind != "touched" for _, r in g.reads[path])
            return Condition(key=key, values=tuple(c for c in choices if c in values), required=required)
    return None


def _kind(g: _Gathered, path: str, reads: list[Read]) -> str:
    """The key's type: the typed read's, else a mapping, a list or raw (as it is)."""
    typed = {r.kind for r in reads} & set(TYPED_KINDS)
    if len(typed) > 1:
        raise ReferenceError(f"{path}: read as {sorted(typed)}: one key, one type")
    if typed:
        return typed.pop()
    if path in g.instances:
        return "mapping"
    if path + "[]" in g.reads:
        return "list"
    return "raw"


def _choice_values(g: _Gathered, parent: str, key: str) -> dict[tuple[int, int], Any]:
    """The value of a choice key in each instance of its mapping (its default where absent)."""
    return {i: _value_of(r) for i, r in g.reads.get(_join(parent, key), ()) if r.kind == "string"}


def _default(g: _Gathered, path: str, parent: str, placed: list[tuple[tuple[int, int], Read]], required: bool,
             condition: Condition | None) -> tuple[Any, str]:
    """The fixed default (REQUIRED: none) and how the table says it."""
    reads = [r for _, r in placed]
    kind = _kind(g, path, reads)
    given = notes.inherited_default(parent, path.rsplit(".", 1)[-1], kind) or notes.DEFAULT_TEXTS.get(path)
    raw = notes.RAW_TYPES.get(path)
    if given or (raw is not None and raw.default_text):
        return REQUIRED, given or raw.default_text
    defaults = [(i, r.default) for i, r in placed if r.default is not REQUIRED]
    distinct = {json.dumps(clean(d), sort_keys=True) for _, d in defaults}
    if condition is not None and condition.required:
        return REQUIRED, f"required ({condition.key}: {', '.join(condition.values)})"
    if required:
        return REQUIRED, "required"
    if kind == "mapping":  # a section: its keys have the defaults
        return REQUIRED, ""
    if len(distinct) > 1 and condition is not None:  # one default per value of the choice key
        value = _choice_values(g, parent, condition.key)
        per = {value[i]: clean(d) for i, d in defaults}
        return REQUIRED, ", ".join(f"{notes.shown(per[v])} ({condition.key}: {v})" for v in condition.values)
    if len(distinct) > 1:
        raise ReferenceError(f"{path}: its default depends on the file ({', '.join(sorted(distinct)[:2])} in "
                             "the runs): say what it is in reference_notes.DEFAULT_TEXTS")
    if defaults:
        d = clean(defaults[0][1])
        return d, "none" if d is None else notes.shown(d)
    if any(r.kind == "touched" for r in reads):
        raise ReferenceError(f"{path}: optional, but its default is not read: say what it is in "
                             "reference_notes.DEFAULT_TEXTS")
    return REQUIRED, "" if path.endswith("[]") else "required in its form"


def _bounds(reads: list[Read]) -> dict[str, Any]:
    """What the reads check: minimum (or > 0), maximum, choices, size."""
    out: dict[str, Any] = {}
    for r in reads:
        if r.positive:
            out.update(minimum=0.0, exclusive_minimum=True)
        elif r.minimum is not None and "minimum" not in out:
            out["minimum"] = r.minimum
        if r.maximum is not None:
            out["maximum"] = r.maximum
        if r.choices is not None:
            out["choices"] = r.choices
        if r.size is not None:
            out["size"] = r.size
    return out


def _key_ref(g: _Gathered, path: str) -> KeyRef:
    """The reads of one path merged, with the notes on it."""
    parent, placed = g.parents[path], g.reads[path]
    reads = [r for _, r in placed]
    kind = _kind(g, path, reads)
    raw = notes.RAW_TYPES.get(path)
    if kind == "raw" and raw is None:
        raise ReferenceError(f"{path}: read as it is (Node.raw): give its type in reference_notes.RAW_TYPES")
    key = "[]" if path.endswith("[]") else path.rsplit(".", 1)[-1]
    in_mapping = parent in g.instances
    condition = _condition(g, path, parent) if in_mapping else None
    required = (in_mapping and {i for i, _ in placed} == set(g.instances[parent])
                and all(r.default is REQUIRED and r.kind != "touched" for r in reads))
    default, default_text = _default(g, path, parent, placed, required, condition)
    family = notes.family_of(parent) if in_mapping else None
    limits = notes.LIMITS.get((family.name, key), notes.Limits()) if family else notes.Limits()
    bounds = {**_bounds(reads), **limits.bounds(), **({"choices": raw.choices} if raw and raw.choices else {})}
    item = g.reads.get(path + "[]")
    item_reads = [r for _, r in item] if item is not None else []
    item_kind = _kind(g, path + "[]", item_reads) if item is not None else ""
    keyed_by_id = f"{path}.<id>" in g.instances
    return KeyRef(
        path=path, parent=parent, key=key, kind=kind, required=required, default=default, default_text=default_text,
        nullable=any(r.default is None or r.kind == "mapping" for r in reads), unit=notes.unit_of(path),
        limits=limits, condition=condition, closed=path in g.closed, keyed_by_id=keyed_by_id, raw=raw,
        type_text=notes.type_text(kind, bounds.get("size"), item_kind, _bounds(item_reads).get("size"), raw,
                                  keyed_by_id),
        range_text=notes.range_text(kind, bounds.get("minimum"), bounds.get("exclusive_minimum", False),
                                    bounds.get("maximum"), bounds.get("exclusive_maximum", False),
                                    bounds.get("choices"), limits),
        description=notes.description(family, key, kind, path) if family else "", **bounds)


def _extra_refs(g: _Gathered) -> list[KeyRef]:
    """The keys of a section that something other than a Node reads (reference_notes.EXTRA_KEYS)."""
    out = []
    for extra in notes.EXTRA_KEYS:
        if extra.section not in g.instances:
            raise ReferenceError(f"{extra.section}: no run reads it, so its extra keys have no section")
        family = notes.family_of(extra.section)
        for key, raw in extra.types.items():
            path = _join(extra.section, key)
            out.append(KeyRef(path=path, parent=extra.section, key=key, kind="raw", type_text=raw.text, required=False,
                              default=REQUIRED, default_text="", nullable=False, unit=notes.unit_of(path), raw=raw,
                              description=notes.description(family, key, "raw", path)))
        g.closed.add(extra.section)
    return out


def build_reference(runs: tuple[Run, ...]) -> tuple[KeyRef, ...]:
    """One KeyRef per path the readers read, in the order they first read it."""
    g = _gather(runs)
    extra = _extra_refs(g)
    refs = [_key_ref(g, path) for path in g.reads]
    sections = {e.section for e in notes.EXTRA_KEYS}
    at = {s: max(k for k, r in enumerate(refs) if r.parent == s) + 1 for s in sections}
    for section in sorted(sections, key=lambda s: -at[s]):
        refs[at[section]:at[section]] = [r for r in extra if r.parent == section]
    return (KeyRef(path="", parent="", key="", kind="mapping", type_text="mapping", required=True, default=REQUIRED,
                   default_text="", nullable=False, unit="", closed="" in g.closed,
                   description=notes.class_summary(notes.family_of("").models[0])), *refs)


def scenario_reference(configs: Path | None = CONFIGS) -> tuple[KeyRef, ...]:
    """The reference of everything the readers read in the samples and the bundled scenarios."""
    return build_reference(recorded_runs(configs))
