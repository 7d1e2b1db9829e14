"""The launcher's children, read from /proc while they run: CPU seconds by role, and pids by command line.
Shared by the benchmarks that measure a real `gcs up`."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator


def _children(parent: int) -> Iterator[tuple[int, list[str], str]]:
    """(pid, the fields of /proc/<pid>/stat after the command name, the command line) of each child."""
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text().rsplit(")", 1)[1].split()  # the name may hold spaces: split after it
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError):
            continue
        if int(stat[1]) == parent:
            yield int(d.name), stat, cmd


def cpu_by_role(pid: int) -> dict[str, float]:
    """CPU seconds of the launcher's children by role, read while they run."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    for _, stat, cmd in _children(pid):
        role = "vehicle" if "simvehicle" in cmd else "agent" if " agent " in cmd else "leader" if " leader " in cmd else "other"
        out[role] = out.get(role, 0.0) + (int(stat[11]) + int(stat[12])) / tick
    return out


def pids_of(parent: int, needle: str) -> list[int]:
    """The children whose command line holds `needle`."""
    return [pid for pid, _, cmd in _children(parent) if needle in cmd]
