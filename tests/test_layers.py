"""The layers hold, as ../shared/docs/layers.json draws them: every file of the product sits on one part (by
path prefix), and no import crosses a pair the drawing forbids ("never"). Read from the code's own import
statements, including imports inside functions, relative imports resolved."""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# the parts of layers.json: each a set of path prefixes (a folder ends in "/")
PARTS: dict[str, tuple[str, ...]] = {
    "Math": ("gcs/control/",),
    "Platform": ("gcs/__init__.py", "gcs/errors.py", "gcs/runtime.py"),  # (the empty package marker with them)
    "Wire": ("gcs/mavlink/",),
    "Scenario": ("gcs/scenario/",),
    "Bus": ("gcs/bus/", "gcs/links/", "gcs/lockstep.py"),
    "Vehicle": ("simvehicle/",),
    "Agent": ("gcs/agent/", "gcs/leader.py"),
    "Ground": ("gcs/topology/", "gcs/sim/", "gcs/report/", "gcs/web/", "gcs/launcher.py", "gcs/launch_lockstep.py",
               "gcs/supervisor.py", "gcs/cli.py", "gcs/__main__.py", "gcs/portcheck.py"),
    "Bench": ("bench/",),
}
# the "never" pairs of layers.json: (importer, imported)
NEVER: frozenset[tuple[str, str]] = frozenset({
    *(("Math", p) for p in ("Platform", "Wire", "Scenario", "Bus", "Vehicle", "Agent", "Ground")),
    *(("Wire", p) for p in ("Scenario", "Bus", "Agent", "Vehicle", "Ground")),
    *(("Scenario", p) for p in ("Bus", "Agent", "Vehicle", "Ground")),
    *(("Bus", p) for p in ("Agent", "Vehicle", "Ground")),
    ("Vehicle", "Agent"), ("Vehicle", "Ground"), ("Agent", "Vehicle"), ("Agent", "Ground"), ("Ground", "Bench"),
    *(("Platform", p) for p in ("Math", "Wire", "Scenario", "Bus")),
})
MAX_MODULE_LINES = 400  # a smell, not a design: a module this long usually holds two jobs
MAX_POSITIONAL = 8  # more values than this go by keyword (a swapped pair of positional arrays passes silently)


def part_of(rel: str) -> str | None:
    """The part a file (path relative to the root, '/'-separated) sits on."""
    found = [name for name, prefixes in PARTS.items()
             if any(rel == p or (p.endswith("/") and rel.startswith(p)) for p in prefixes)]
    assert len(found) <= 1, f"{rel} sits on {found}"
    return found[0] if found else None


def _module_path(module: str) -> str | None:
    """The file of a project module, relative to the root (None: an attribute of a module, or not ours)."""
    path = module.replace(".", "/")
    if (ROOT / f"{path}.py").exists():
        return f"{path}.py"
    if (ROOT / path / "__init__.py").exists():
        return f"{path}/__init__.py"
    return None


@functools.cache
def _tree(path: Path) -> ast.Module:
    """A module's syntax tree, parsed once for the checks that read it."""
    return ast.parse(path.read_text())


def _imports(path: Path) -> set[str]:
    """Every project module a file imports (absolute names; relative imports resolved)."""
    tree = _tree(path)
    rel = path.relative_to(ROOT).with_suffix("").parts
    package = list(rel[:-1])  # a module's package, and an __init__'s own
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[: len(package) - node.level + 1] + ([base] if base else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in out if m.split(".")[0] in ("gcs", "simvehicle", "bench")}


SOURCES = sorted(p for d in ("gcs", "simvehicle", "bench") for p in (ROOT / d).rglob("*.py"))
IDS = [str(p.relative_to(ROOT)) for p in SOURCES]


@pytest.mark.parametrize("path", SOURCES, ids=IDS)
def test_each_file_sits_on_a_part(path: Path) -> None:
    assert part_of(path.relative_to(ROOT).as_posix()) is not None, "add it to a part of layers.json (and PARTS)"


@pytest.mark.parametrize("path", SOURCES, ids=IDS)
def test_no_import_crosses_a_never(path: Path) -> None:
    here = part_of(path.relative_to(ROOT).as_posix())
    crossing = sorted(f"{m} ({there})" for m in _imports(path)
                      if (file := _module_path(m)) is not None and (there := part_of(file)) is not None
                      and (here, there) in NEVER)
    assert crossing == [], f"{here} never imports these parts: {crossing}"


@pytest.mark.parametrize("path", SOURCES, ids=IDS)
def test_modules_stay_small(path: Path) -> None:
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.relative_to(ROOT)} has {lines} lines (at most {MAX_MODULE_LINES}): split it by job"


def test_the_checks_see_real_violations() -> None:
    """The reader finds imports inside functions and resolves relative ones, and the parts are read by prefix
    (so the rules above can fail)."""
    assert "gcs.agent.loop" in _imports(ROOT / "gcs" / "agent" / "process.py")
    assert "gcs.bus.session" in _imports(ROOT / "gcs" / "web" / "run.py")
    assert part_of("gcs/agent/loop.py") == "Agent" and part_of("gcs/agentx.py") is None
    assert part_of("gcs/control/observer.py") == "Math" and ("Math", "Scenario") in NEVER
    assert ("Agent", "Scenario") not in NEVER and ("Ground", "Agent") not in NEVER


@pytest.mark.parametrize("path", SOURCES, ids=IDS)
def test_each_module_says_what_it_owns(path: Path) -> None:
    text = path.read_text()
    if not text.strip():
        pytest.skip("an empty package marker")
    assert ast.get_docstring(_tree(path)), "start it with a docstring: what this module owns"


def positional_parameters(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list[str]:
    """The values a function takes by position: not self or cls, nor `m`, the namespace a law written over
    components computes with (`gcs.control.numerics.ns`)."""
    return [a.arg for a in fn.args.posonlyargs + fn.args.args if a.arg not in ("self", "cls", "m")]


@pytest.mark.parametrize("path", SOURCES, ids=IDS)
def test_long_signatures_take_keywords(path: Path) -> None:
    """A function of more than MAX_POSITIONAL values takes them by keyword (`*,`): `formation_tick(p=..., v=...,
    p_hat=...)`, never 15 arrays in a row (records of many fields are keyword-only dataclasses likewise)."""
    long = [f"{fn.name} (line {fn.lineno}): {len(positional_parameters(fn))} positional"
            for fn in ast.walk(_tree(path)) if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef))
            and len(positional_parameters(fn)) > MAX_POSITIONAL]
    assert not long, f"{path.relative_to(ROOT)}: {long}: make the values keyword-only"


def test_the_signature_check_counts_what_goes_by_position() -> None:
    fn = ast.parse("def f(self, a, b, /, c, *, d, e): pass").body[0]
    assert positional_parameters(fn) == ["a", "b", "c"]
    law = ast.parse("def formation_tick(*, p, v, p_hat): pass").body[0]
    assert positional_parameters(law) == []
