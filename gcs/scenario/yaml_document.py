"""A scenario file's YAML -> its plain value and where each key path starts, in one walk of the composed document.

PyYAML's own constructor is generic (anchors, recursion, any tag) and a separate walk found the positions; a
10,000-agent edge list is ~200,000 nodes, so both walks and the resolver's regular expressions per scalar were most
of its load. Here: one walk builds the value and the positions together, the plain forms of the scalars a scenario
holds (strings, decimal integers and floats) are read directly, and every other scalar (null, booleans, 0x1F,
1_000, .inf, timestamps, merge keys) goes to PyYAML's safe constructor, so the value is what `yaml.safe_load` gives.
"""
from __future__ import annotations

from typing import Any

import yaml

from .model import ScenarioError

_BASE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml where installed

_STR, _INT, _FLOAT = "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"
_SEQ, _MAP, _MERGE = "tag:yaml.org,2002:seq", "tag:yaml.org,2002:map", "tag:yaml.org,2002:merge"

Positions = dict[str, tuple[int, int]]


class _ScenarioLoader(_BASE_LOADER):  # type: ignore[misc, valid-type]
    """The safe loader, its scalar tags remembered: a swarm's file says the same ids and weights thousands of times,
    and a safe loader's tag depends on the text alone (there are no path resolvers)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._tags: dict[tuple[str, Any], str] = {}

    def resolve(self, kind: type, value: Any, implicit: Any) -> str:
        if kind is not yaml.ScalarNode:
            return super().resolve(kind, value, implicit)
        key = (value, implicit)
        tag = self._tags.get(key)
        if tag is None:
            tag = self._tags[key] = super().resolve(kind, value, implicit)
        return tag


def compose(text: str) -> yaml.Node | None:
    """The document's node tree (a yaml.YAMLError where the text is not YAML)."""
    loader = _ScenarioLoader(text)
    try:
        return loader.get_single_node()
    finally:
        loader.dispose()


def read_document(text: str, source: str) -> tuple[Any, Positions]:
    """The value of the YAML `text` (as `yaml.safe_load`) and, for each key path as the reader names paths
    (`control.observer.k1`, `agents[2].offset_m`), its 1-based line and column. A key given twice in one mapping is
    refused (YAML would keep the last one silently); a yaml.YAMLError where the text is not YAML."""
    root = compose(text)
    if root is None:
        return None, {}
    walk = _Walk(source)
    return walk.value(root, ""), walk.positions


class _Walk:
    def __init__(self, source: str) -> None:
        self.source = source
        self.positions: Positions = {}
        self.constructor = yaml.SafeLoader("")  # the scalars and merges past the plain forms
        self._open: set[int] = set()  # the collections being built (an alias back into one is a cycle)
        # mappings whose keys were checked: PyYAML's merge (`<<: *base`) flattens a node in place, so an alias to it
        # seen later holds a merged key and its override both, which is not a key given twice
        self._checked: set[int] = set()

    def value(self, node: yaml.Node, path: str) -> Any:
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node)
        if id(node) in self._open:
            self.fail(node, path, "an alias refers back into itself: a scenario holds no recursive values")
        self._open.add(id(node))
        try:
            if isinstance(node, yaml.SequenceNode) and node.tag == _SEQ:
                return self.sequence(node, path)
            if isinstance(node, yaml.MappingNode) and node.tag == _MAP:
                return self.mapping(node, path)
            return self.constructor.construct_object(node, deep=True)  # an explicit tag (!!set, !!omap, ...)
        finally:
            self._open.discard(id(node))

    def sequence(self, node: yaml.SequenceNode, path: str) -> list:
        out = []
        for k, item in enumerate(node.value):
            child = f"{path}[{k}]"
            self.positions[child] = (item.start_mark.line + 1, item.start_mark.column + 1)
            out.append(self.value(item, child))
        return out

    def mapping(self, node: yaml.MappingNode, path: str) -> dict:
        merged = any(key.tag == _MERGE for key, _ in node.value)
        out: dict = {}
        first_line: dict[str, int] | None = None if id(node) in self._checked else {}
        self._checked.add(id(node))
        for key, item in node.value:
            if not isinstance(key, yaml.ScalarNode):
                self.fail(key, path or "the document", "a key must be a plain value, not a list or mapping")
            name = str(key.value)
            line = key.start_mark.line + 1
            child = f"{path}.{name}" if path else name
            if first_line is not None:
                if name in first_line:
                    self.fail(key, child, f"given twice (first on line {first_line[name]}): remove one")
                first_line[name] = line
            self.positions[child] = (line, key.start_mark.column + 1)
            item_value = self.value(item, child)
            if not merged:
                out[self.scalar(key)] = item_value  # a flattened merge: its own pairs come last and win
        if merged:  # `<<: *base`: PyYAML's own merge order and override rules
            return self.constructor.construct_object(node, deep=True)
        return out

    def scalar(self, node: yaml.ScalarNode) -> Any:
        tag, text = node.tag, node.value
        if tag == _STR:
            return text
        if tag == _INT:
            digits = text[1:] if text[:1] == "-" else text
            if digits.isascii() and digits.isdigit() and (digits == "0" or digits[0] != "0"):
                return int(text)  # decimal (0b, 0x, 0o17, 1_000 and 1:30 are PyYAML's)
        elif tag == _FLOAT and "_" not in text and ":" not in text:
            try:
                return float(text)  # decimal (.inf, .nan, 1_0.5 and 1:30.5 are PyYAML's)
            except ValueError:
                pass
        return self.constructor.construct_object(node, deep=True)

    def fail(self, node: yaml.Node, path: str, problem: str) -> None:
        mark = node.start_mark
        raise ScenarioError(f"{self.source}:{mark.line + 1}:{mark.column + 1}: {path}: {problem}")
