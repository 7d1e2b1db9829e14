"""Agent id lists on command lines: `1-16`, `1,3,5-8` (`simvehicle --ids`, `gcs agent --ids`)."""
from __future__ import annotations

import argparse
from typing import Sequence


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


def id_text(ids: Sequence[int]) -> str:
    """The inverse of `id_list` (for one id or more), order kept: each run of consecutive increasing ids as `a-b`
    (1, 2, 3, 5 -> `1-3,5`)."""
    runs: list[list[int]] = []
    for i in ids:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ",".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in runs)
