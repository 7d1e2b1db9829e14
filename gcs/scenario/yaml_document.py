"""A scenario file's YAML -> its plain value and where each key path starts, in one walk of the composed document.

PyYAML's own constructor is generic (anchors, recursion, any tag) and a separate walk found the positions; a
10,000-agent edge list is ~200,000 nodes, so both walks and the resolver's regular expressions per scalar were most
of its load. Here: one walk builds the value and the positions together, the plain forms of the scalars a scenario
holds (strings, decimal integers and floats) are read directly, and every other scalar (null, booleans, 0x1F,
1_000, .inf, timestamps, merge keys) goes to PyYAML's safe constructor, so the value is what `yaml.safe_load` gives.
"""
from __future__ import annotations

from typing import Any, NoReturn

import yaml

from .model import ScenarioError

_BASE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml where installed

_STR, _INT, _FLOAT = "tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"
_SEQ, _MAP, _MERGE = "tag:yaml.org,2002:seq", "tag:yaml.org,2002:map", "tag:yaml.org,2002:merge"
_VALUE = "tag:yaml.org,2002:value"  # the `=` key, which PyYAML reads as the string "="

Positions = dict[str, tuple[int, int]]
_NOT_BUILT = object()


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
    """The value of the YAML `text` (as `yaml.safe_load`: an alias is the same object as its anchor) and, for each key
    path as the reader names paths (`control.observer.k1`, `agents[2].offset_m`), its 1-based line and column. A key
    given twice in one mapping is refused (YAML would keep the last one silently), as is a value PyYAML cannot read
    for its tag (`0x_`, `2001-02-30`, `!!int foo`), at its line; a yaml.YAMLError where the text is not YAML."""
    root = compose(text)
    if root is None:
        return None, {}
    walk = _Walk(source)
    try:
        return walk.value(root, ""), walk.positions
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply to read (a scenario is a few levels deep)") from None


class _Walk:
    def __init__(self, source: str) -> None:
        self.source = source
        self.positions: Positions = {}
        self.constructor = yaml.SafeLoader("")  # the scalars and merges past the plain forms
        self._open: set[int] = set()  # the collections being built (an alias back into one is a cycle)
        self._built: dict[int, Any] = {}  # each collection node's value, built once: an alias shares it

    def value(self, node: yaml.Node, path: str) -> Any:
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, path)
        key = id(node)
        built = self._built.get(key, _NOT_BUILT)
        if built is _NOT_BUILT:  # or built by PyYAML, inside a merge or a tagged collection
            built = self.constructor.constructed_objects.get(node, _NOT_BUILT)
        if built is not _NOT_BUILT:  # an alias: the anchor's value, and the positions under this path too
            self.place(node, path)
            return built
        if key in self._open:
            self.fail(node, path, "an alias refers back into itself: a scenario holds no recursive values")
        self._open.add(key)
        try:
            if isinstance(node, yaml.SequenceNode) and node.tag == _SEQ:
                out = self.sequence(node, path)
            elif isinstance(node, yaml.MappingNode) and node.tag == _MAP:
                out = self.mapping(node, path)
            else:  # an explicit tag (!!set, !!omap, ...)
                self.place(node, path)
                out = self.construct(node, path)
        finally:
            self._open.discard(key)
        self._built[key] = out
        return out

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
        first_line: dict[str, int] = {}
        for key, item in node.value:
            if not isinstance(key, yaml.ScalarNode):
                self.fail(key, path or "the document", "a key must be a plain value, not a list or mapping")
            name = str(key.value)
            line = key.start_mark.line + 1
            child = f"{path}.{name}" if path else name
            if name in first_line:
                self.fail(key, child, f"given twice (first on line {first_line[name]}): remove one")
            first_line[name] = line
            self.positions[child] = (line, key.start_mark.column + 1)
            item_value = self.value(item, child)
            if not merged:
                out[key.value if key.tag == _VALUE else self.scalar(key, child)] = item_value
        if merged:  # `<<: *base`: PyYAML's own merge order and override rules
            return self.construct(node, path)
        return out

    def scalar(self, node: yaml.ScalarNode, path: str) -> Any:
        tag, text = node.tag, node.value
        if tag == _STR:
            return text
        if tag == _INT:
            digits = text[1:] if text[:1] == "-" else text
            if digits.isascii() and digits.isdigit() and (digits == "0" or digits[0] != "0") and len(digits) < 4000:
                return int(text)  # decimal (0b, 0x, 0o17, 1_000, 1:30 and Python's digit limit are PyYAML's)
        elif tag == _FLOAT and "_" not in text and ":" not in text:
            try:
                return float(text)  # decimal (.inf, .nan, 1_0.5 and 1:30.5 are PyYAML's)
            except ValueError:
                pass
        return self.construct(node, path)

    def construct(self, node: yaml.Node, path: str) -> Any:
        """PyYAML's safe constructor for this node (its own tags, merges and checks); what it builds of the nodes
        below stays in its `constructed_objects`, where `value` finds it for an alias to one of them."""
        try:
            return self.constructor.construct_object(node, deep=True)
        except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError) as exc:
            shown = node.value if isinstance(node, yaml.ScalarNode) else node.tag
            self.fail(node, path, f"not a valid {node.tag.rsplit(':', 1)[-1]}: {shown!r} ({exc})")

    def place(self, node: yaml.Node, path: str) -> None:
        """The positions under `path` of a collection already built (an alias) or built by PyYAML (a tagged one)."""
        todo = [(node, path)]
        while todo:
            node, path = todo.pop()
            if isinstance(node, yaml.MappingNode):
                for key, item in node.value:
                    child = f"{path}.{key.value}" if path else str(key.value)
                    self.positions[child] = (key.start_mark.line + 1, key.start_mark.column + 1)
                    todo.append((item, child))
            elif isinstance(node, yaml.SequenceNode):
                for k, item in enumerate(node.value):
                    child = f"{path}[{k}]"
                    self.positions[child] = (item.start_mark.line + 1, item.start_mark.column + 1)
                    todo.append((item, child))

    def fail(self, node: yaml.Node, path: str, problem: str) -> NoReturn:
        mark = node.start_mark
        raise ScenarioError(f"{self.source}:{mark.line + 1}:{mark.column + 1}: {path or 'the document'}: {problem}")
