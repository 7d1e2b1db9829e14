"""Agent id lists on command lines: `1-16`, `1,3,5-8` (`simvehicle --ids`, `gcs agent --ids`)."""
from __future__ import annotations

import argparse


def id_list(text: str) -> tuple[int, ...]:
    """`1-16`, `1,3,5-8`: agent ids in the order given, each once."""
    out: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.strip().partition("-")
        try:
            first, last = int(lo), int(hi) if sep else int(lo)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected ids like 1-16 or 1,3,5-8, got {text!r}") from None
        if last < first:
            raise argparse.ArgumentTypeError(f"range {part!r} runs backwards")
        out += [i for i in range(first, last + 1) if i not in out]
    if not out:
        raise argparse.ArgumentTypeError("no ids given")
    return tuple(out)


def id_text(ids: "tuple[int, ...] | list[int]") -> str:
    """The inverse of `id_list`, order kept: each run of consecutive increasing ids as `a-b` (1, 2, 3, 5 -> `1-3,5`)."""
    parts: list[str] = []
    run: list[int] = []
    for i in ids:
        if run and i == run[-1] + 1:
            run.append(i)
            continue
        if run:
            parts.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
        run = [i]
    if run:
        parts.append(str(run[0]) if len(run) == 1 else f"{run[0]}-{run[-1]}")
    return ",".join(parts)
