"""What the scenario readers read, logged while a scenario is read under `recording()`: each mapping a
`reader.Node` opens, each key it reads (how, with which default and limits) and each mapping it closes to
unknown keys. The reference (docs/scenario.md) and the JSON Schema are built from this log (see `reference`),
so they say what the readers themselves accept."""
from __future__ import annotations

from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any, Iterator


class _Required:
    """The default of a key that has none: the reader refuses a file without it."""

    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()

READ_KINDS = ("raw", "mapping", "number", "integer", "string", "vector", "boolean", "path", "endpoints", "matrix",
              "touched")  # touched: marked as read without a read (an optional key the reader looked for)


@dataclass(frozen=True, kw_only=True)
class Opened:
    """A mapping a Node was made of."""

    mapping: int  # its index in the log (the reads name it by this)
    path: str  # as the Node names it in messages ("agents[2].vehicle"; "" the top level)
    keys: tuple[Any, ...]  # the keys it has in the file


@dataclass(frozen=True, kw_only=True)
class Read:
    """One key read from a mapping."""

    mapping: int  # the Opened it was read from
    key: Any  # as the reader asked for it (a str; the file's own key where the reader iterates over them)
    kind: str  # one of READ_KINDS
    default: Any  # REQUIRED: none
    present: bool  # the key is in the file
    value: Any  # the file's value (None when absent)
    positive: bool = False
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[Any, ...] | None = None
    size: int | None = None  # vector: its length; matrix: its dimensions (1 or 2)


@dataclass(frozen=True, kw_only=True)
class Finished:
    """A mapping whose unknown keys were refused (`Node.finish`)."""

    mapping: int


Event = Opened | Read | Finished
_LOG: ContextVar[list | None] = ContextVar("scenario_read_log", default=None)


@contextmanager
def recording() -> Iterator[list[Event]]:
    """Log every Node made and read inside the block into the yielded list."""
    log: list[Event] = []
    token = _LOG.set(log)
    try:
        yield log
    finally:
        _LOG.reset(token)


def active_log() -> list[Event] | None:
    """The log being recorded into, or None (the readers' normal, unrecorded use)."""
    return _LOG.get()
