"""A typed reader of YAML mappings: every read names the file and key path, and `finish` refuses the keys
nobody read. Generic; the scenario's sections are read with it in `sections`."""
from __future__ import annotations

import math
from typing import Any, Callable, Iterable

import numpy as np

from .model import ScenarioError

_MISSING = object()


class Node:
    """A mapping being read; remembers which keys were used so the rest can be reported."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.source, self.path = source, path
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {type(data).__name__}")
        self.data: dict = data
        self.used: set[str] = set()

    def where(self, key: str | None = None) -> str:
        path = f"{self.path}.{key}" if key and self.path else (key or self.path or "<top level>")
        return f"{self.source}: {path}"

    def fail(self, msg: str, key: str | None = None) -> None:
        raise ScenarioError(f"{self.where(key)}: {msg}")

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                self.fail("is required", key)
            return default
        return self.data[key]

    def node(self, key: str, required: bool = False) -> "Node":
        val = self.raw(key, _MISSING if required else {})
        return Node(val if val is not None else {}, f"{self.path}.{key}" if self.path else key, self.source)

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False, min_value: float | None = None) -> float:
        val = self.raw(key, default)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            self.fail(f"expected a finite number, got {val!r}", key)
        if positive and not val > 0:
            self.fail(f"expected a number > 0, got {val!r}", key)
        if min_value is not None and val < min_value:
            self.fail(f"expected a number >= {min_value}, got {val!r}", key)
        return float(val)

    def integer(self, key: str, default: Any = _MISSING, *, min_value: int | None = None, max_value: int | None = None) -> int:
        val = self.raw(key, default)
        if isinstance(val, bool) or not isinstance(val, int):
            self.fail(f"expected an integer, got {val!r}", key)
        if (min_value is not None and val < min_value) or (max_value is not None and val > max_value):
            self.fail(f"expected an integer in [{min_value}, {max_value}], got {val}", key)
        return int(val)

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str:
        val = self.raw(key, default)
        if not isinstance(val, str) or not val:
            self.fail(f"expected a non-empty string, got {val!r}", key)
        if choices is not None and val not in choices:
            self.fail(f"expected one of {sorted(choices)}, got {val!r}", key)
        return val

    def vector(self, key: str, default: Any = _MISSING, size: int = 3) -> tuple[float, ...]:
        val = self.raw(key, default)
        if (
            not isinstance(val, (list, tuple))
            or len(val) != size
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in val)
        ):
            self.fail(f"expected a list of {size} finite numbers, got {val!r}", key)
        return tuple(float(x) for x in val)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used)) or "none"
            self.fail(f"unknown key(s) {unknown} (known here: {known})")


def build(node: Node, key: str, fn: Callable[..., Any], **kwargs: Any) -> Any:
    """Construct a frozen parameter object, turning its own validation error into a located one."""
    try:
        return fn(**kwargs)
    except (ValueError, TypeError) as exc:
        node.fail(str(exc), key)


def endpoints(n: Node, key: str) -> tuple[str, ...]:
    val = n.raw(key, [])
    if not isinstance(val, list) or not all(isinstance(c, str) and "/" in c for c in val):
        n.fail(f"expected a list of Zenoh endpoints like tcp/10.0.0.2:7447, got {val!r}", key)
    return tuple(val)


def path(n: Node, key: str) -> str | None:
    val = n.raw(key, None)
    if val is not None and (not isinstance(val, str) or not val):
        n.fail(f"expected a file path, got {val!r}", key)
    return val


def boolean(n: Node, key: str, default: bool) -> bool:
    val = n.raw(key, default)
    if not isinstance(val, bool):
        n.fail(f"expected true or false, got {val!r}", key)
    return val


def matrix(n: Node, key: str, rows: int, cols: int | None) -> np.ndarray:
    val = n.raw(key)
    try:
        arr = np.array(val, dtype=float)
    except (TypeError, ValueError, OverflowError):
        n.fail(f"expected numbers, got {val!r}", key)
    shape = (rows, cols) if cols is not None else (rows,)
    if arr.shape != shape:
        n.fail(f"expected shape {shape} for {rows} agents, got {arr.shape}", key)
    return arr
