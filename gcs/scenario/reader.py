"""A typed reader of YAML mappings: every read names the file and key path, and `finish` refuses the keys
nobody read (naming the closest known one). Generic; the scenario's sections are read with it in `read_swarm`,
`read_graph`, `read_links` and `read_run`. Under `read_events.recording()` every read is logged too: the scenario reference is built from that log."""
from __future__ import annotations

import difflib
import math
from typing import Any, Callable, Iterable

import numpy as np

from .model import ScenarioError
from .read_events import REQUIRED, Finished, Opened, Read, active_log

_MISSING = REQUIRED


class Source(str):
    """A scenario file's name that also knows where each key path sits in it (line, column; 1-based), so every
    error names the line as well as the key. A plain str works too (no positions: an override, a generated
    mapping)."""

    positions: dict[str, tuple[int, int]]

    def __new__(cls, name: str, positions: dict[str, tuple[int, int]] | None = None) -> "Source":
        self = super().__new__(cls, name)
        self.positions = positions or {}
        return self


def located(source: str, path: str) -> str:
    """`file:line:col` of a key path (or of the nearest enclosing mapping the file has), else `file`."""
    positions = getattr(source, "positions", None)
    probe = path
    while positions and probe:
        if probe in positions:
            line, col = positions[probe]
            return f"{source}:{line}:{col}"
        probe = probe.rsplit(".", 1)[0] if "." in probe else (probe.rsplit("[", 1)[0] if "[" in probe else "")
    return str(source)


class Node:
    """A mapping being read; remembers which keys were used so the rest can be reported."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        self.source, self.path = source, path
        if not isinstance(data, dict):
            self.fail(f"expected a mapping, got {type(data).__name__}")
        self.data: dict = data
        self.used: set[str] = set()
        self._log = active_log()  # recording for the reference (read_events); None otherwise
        if self._log is not None:
            self._mapping, self._logged = len(self._log), set()
            self._log.append(Opened(mapping=self._mapping, path=path, keys=tuple(data)))

    def where(self, key: str | None = None) -> str:
        path = f"{self.path}.{key}" if key and self.path else (key or self.path or "<top level>")
        return f"{located(self.source, path)}: {path}"

    def fail(self, msg: str, key: str | None = None) -> None:
        raise ScenarioError(f"{self.where(key)}: {msg}")

    def raw(self, key: str, default: Any = _MISSING) -> Any:
        return self._take(key, default, "raw")

    def _take(self, key: str, default: Any, kind: str, **limits: Any) -> Any:
        """The key's value (or its default), logged as read this way while recording."""
        self.used.add(key)
        if self._log is not None:
            self._logged.add(key)
            self._log.append(Read(mapping=self._mapping, key=key, kind=kind, default=default, present=key in self.data,
                                  value=self.data.get(key), **limits))
        if key not in self.data:
            if default is _MISSING:
                self.fail("is required", key)
            return default
        return self.data[key]

    def node(self, key: str, required: bool = False) -> "Node":
        val = self._take(key, _MISSING if required else {}, "mapping")
        return Node(val if val is not None else {}, f"{self.path}.{key}" if self.path else key, self.source)

    def number(self, key: str, default: Any = _MISSING, *, positive: bool = False, min_value: float | None = None) -> float:
        val = self._take(key, default, "number", positive=positive, minimum=min_value)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            self.fail(f"expected a finite number, got {val!r}", key)
        if positive and not val > 0:
            self.fail(f"expected a number > 0, got {val!r}", key)
        if min_value is not None and val < min_value:
            self.fail(f"expected a number >= {min_value}, got {val!r}", key)
        return float(val)

    def integer(self, key: str, default: Any = _MISSING, *, min_value: int | None = None, max_value: int | None = None) -> int:
        val = self._take(key, default, "integer", minimum=min_value, maximum=max_value)
        if isinstance(val, bool) or not isinstance(val, int):
            self.fail(f"expected an integer, got {val!r}", key)
        if (min_value is not None and val < min_value) or (max_value is not None and val > max_value):
            self.fail(f"expected an integer in [{min_value}, {max_value}], got {val}", key)
        return int(val)

    def string(self, key: str, default: Any = _MISSING, choices: Iterable[str] | None = None) -> str:
        choices = None if choices is None else tuple(choices)
        val = self._take(key, default, "string", choices=choices)
        if not isinstance(val, str) or not val:
            self.fail(f"expected a non-empty string, got {val!r}", key)
        if choices is not None and val not in choices:
            self.fail(f"expected one of {sorted(choices)}, got {val!r}", key)
        return val

    def vector(self, key: str, default: Any = _MISSING, size: int = 3) -> tuple[float, ...]:
        val = self._take(key, default, "vector", size=size)
        if (
            not isinstance(val, (list, tuple))
            or len(val) != size
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in val)
        ):
            self.fail(f"expected a list of {size} finite numbers, got {val!r}", key)
        return tuple(float(x) for x in val)

    def finish(self) -> None:
        if self._log is not None:
            for key in sorted(self.used - self._logged, key=str):  # marked as read by hand (an optional key)
                self._log.append(Read(mapping=self._mapping, key=key, kind="touched", default=_MISSING,
                                      present=key in self.data, value=self.data.get(key)))
            self._log.append(Finished(mapping=self._mapping))
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used)) or "none"
            where = located(self.source, f"{self.path}.{unknown[0]}" if self.path else str(unknown[0]))
            raise ScenarioError(f"{where}: {self.path or '<top level>'}: unknown key(s) {unknown} (known here: {known})"
                                f"{did_you_mean(unknown, self.used)}")


def did_you_mean(unknown: Iterable[Any], known: Iterable[Any]) -> str:
    """` (did you mean observer?)`: the closest known key of each unknown one that has a close one; or ""."""
    names = sorted(str(k) for k in known)
    hints = [(str(key), close[0]) for key in unknown if (close := difflib.get_close_matches(str(key), names, n=1))]
    if not hints:
        return ""
    if len(hints) == 1:
        return f" (did you mean {hints[0][1]}?)"
    return " (did you mean " + ", ".join(f"{match} for {key}" for key, match in hints) + "?)"


def build(node: Node, key: str, fn: Callable[..., Any], **kwargs: Any) -> Any:
    """Construct a frozen parameter object, turning its own validation error into a located one."""
    try:
        return fn(**kwargs)
    except (ValueError, TypeError) as exc:
        node.fail(str(exc), key)


def endpoints(n: Node, key: str) -> tuple[str, ...]:
    val = n._take(key, [], "endpoints")
    if not isinstance(val, list) or not all(isinstance(c, str) and "/" in c for c in val):
        n.fail(f"expected a list of Zenoh endpoints like tcp/10.0.0.2:7447, got {val!r}", key)
    return tuple(val)


def path(n: Node, key: str) -> str | None:
    val = n._take(key, None, "path")
    if val is not None and (not isinstance(val, str) or not val):
        n.fail(f"expected a file path, got {val!r}", key)
    return val


def boolean(n: Node, key: str, default: bool) -> bool:
    val = n._take(key, default, "boolean")
    if not isinstance(val, bool):
        n.fail(f"expected true or false, got {val!r}", key)
    return val


def matrix(n: Node, key: str, rows: int, cols: int | None) -> np.ndarray:
    val = n._take(key, _MISSING, "matrix", size=1 if cols is None else 2)
    try:
        arr = np.array(val, dtype=float)
    except (TypeError, ValueError, OverflowError):
        n.fail(f"expected numbers, got {val!r}", key)
    shape = (rows, cols) if cols is not None else (rows,)
    if arr.shape != shape:
        n.fail(f"expected shape {shape} for {rows} agents, got {arr.shape}", key)
    return arr
