"""Every bad invocation of `gcs` and `simvehicle` exits 2 with one line on stderr that names what is wrong, prints
no traceback and leaves no file behind. The table is generated per command where the mistake is the same for all
(an unknown flag, a missing or absent scenario, a bad --log-level or --set), then lists the particular ones."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import SUBCOMMANDS
from gcs.cli import main as gcs_main
from simvehicle.cli import main as simvehicle_main

ROOT = Path(__file__).resolve().parents[1]
SQUARE4 = str(ROOT / "configs" / "square4.yaml")
READS_A_SCENARIO = ("up", "start", "agent", "leader", "router", "relay", "sim", "sweep")
NEEDS = {"agent": ("--id", "1"), "sweep": ("--set", "control.observer.k1=10,20")}


def _generated() -> list[tuple[list[str], str]]:
    out = []
    for name in (c.name for c in SUBCOMMANDS):
        if name in READS_A_SCENARIO:
            out.append(([name, SQUARE4, *NEEDS.get(name, ()), "--no-such-flag"], "unrecognized arguments: --no-such-flag"))
        else:  # what is missing first (a sub-command) is named first
            out.append(([name, "--no-such-flag"], ""))
    for name in READS_A_SCENARIO:
        extra = list(NEEDS.get(name, ()))
        out.append(([name, "/no/such/scenario.yaml", *extra], "cannot read scenario file"))
        out.append(([name, SQUARE4, "--log-level", "loud", *extra], "'loud' is not one of DEBUG, INFO"))
        out.append(([name, SQUARE4, "--set", "control.rate_hz=fast", *extra], "control.rate_hz: expected a finite"))
        out.append(([name, SQUARE4, "--set", "contrl.rate_hz=100", *extra], "did you mean control"))
    for name in ("up", "start", "agent", "leader", "sim"):
        out.append(([name, *NEEDS.get(name, ())], "no scenario file given"))
    return out


PARTICULAR = [
    (["sim", SQUARE4, "--duration", "-1"], "--duration: '-1': expected a number of seconds > 0"),
    (["sim", SQUARE4, "--duration", "nan"], "expected a number of seconds > 0"),
    (["up", SQUARE4, "--duration", "0"], "expected a number of seconds > 0"),
    (["up", SQUARE4, "--delay-ms", "-3"], "links.mavlink.delay_ms: expected a number >= 0"),
    (["up", SQUARE4, "--loss", "2"], "links.mavlink.loss: expected a probability in [0, 1]"),
    (["up", SQUARE4, "--instance", "-5"], "instance: expected an integer in [0, 400]"),
    (["up", SQUARE4, "--only", "agents=9"], "no agent with id 9"),
    (["up", SQUARE4, "--only", "vehicles"], "unknown part 'vehicles'"),
    (["up", SQUARE4, "--vehicles", "some"], "invalid choice: 'some'"),
    (["up", SQUARE4, "--web", "host:xx"], "port 'xx' is not a number"),
    (["up", SQUARE4, "--set", "foo"], "expected key.path=value"),
    (["up", SQUARE4, "--config", str(ROOT / "configs" / "ring16.yaml")], "two scenarios given"),
    (["agent", SQUARE4, "--id", "99"], "no agent with id 99"),
    (["agent", SQUARE4, "--ids", "1-x"], "--ids"),
    (["scenario", "new", "--agents", "4", "--pins", "1,x", "-o", "{tmp}/new.yaml"], "'x' is not an agent id"),
    (["scenario", "new", "--agents", "4", "--topology", "k-nearest:0", "-o", "{tmp}/new.yaml"], "K must be an integer >= 1"),
    (["scenario", "new", "--agents", "4", "--topology", "k-nearest:9", "-o", "{tmp}/new.yaml"], "K must be at most 3"),
    (["scenario", "new", "--agents", "4", "--spacing", "0.5", "-o", "{tmp}/new.yaml"], "below safety.min_separation_m"),
    (["scenario", "new", "--agents", "0", "-o", "{tmp}/new.yaml"], "need at least one agent"),
    (["scenario", "new", "--agents", "4", "--shape", "star", "-o", "{tmp}/new.yaml"], "invalid choice: 'star'"),
    (["scenario", "new", "--agents", "4", "--topology", "star", "-o", "{tmp}/new.yaml"], "unknown topology 'star'"),
    (["scenario", "new", "--agents", "4", "-o", "{tmp}/exists.yaml"], "exists: give --force"),
    (["report", "{tmp}/nowhere"], "not a run directory"),
    (["report", "{tmp}", "{tmp}"], "name the merged run with -o DIR"),
    (["web", "{tmp}/nothing-here"], "no such run directory or scenario file"),
    (["topology", "cut", "a", "2", "--config", SQUARE4], "argument receiver: invalid int value: 'a'"),
    (["topology", "show"], "give --config SCENARIO"),
    (["topology", "set", "--leader", "1,x", "--config", SQUARE4], "--leader expects agent ids"),
    (["topology", "cut", "2", "3", "--config", SQUARE4, "--timeout", "-1"], "expected a number of seconds > 0"),
]

CASES = _generated() + PARTICULAR


@pytest.fixture
def in_tmp(tmp_path: Path, monkeypatch):
    (tmp_path / "exists.yaml").write_text("# a file the user wrote\n")
    (tmp_path / "nowhere").mkdir()
    monkeypatch.chdir(tmp_path)  # anything written by mistake lands here, where the test looks
    return tmp_path


def _run(main, argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's own refusals
        return int(exc.code)


def test_the_table_is_big_enough():
    assert len(CASES) >= 30


@pytest.mark.parametrize("argv, words", CASES, ids=[" ".join(a)[:60] for a, _ in CASES])
def test_a_bad_gcs_invocation_is_one_line_and_exit_2(argv, words, in_tmp, capsys):
    before = sorted(p.name for p in in_tmp.rglob("*"))
    argv = [a.replace("{tmp}", str(in_tmp)) for a in argv]
    code = _run(gcs_main, argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert words in lines[0], lines[0]
    assert lines[0].startswith("gcs"), lines[0]
    assert sorted(p.name for p in in_tmp.rglob("*")) == before  # no file left behind
    assert (in_tmp / "exists.yaml").read_text() == "# a file the user wrote\n"


@pytest.mark.parametrize("argv, words", [
    (["--id", "1"], "no scenario file given"),
    ([SQUARE4, "--id", "z"], "argument --id: invalid int value: 'z'"),
    ([SQUARE4, "--id", "9"], "no agent with id 9"),
    ([SQUARE4, "--id", "1", "--log-level", "loud"], "'loud' is not one of"),
    ([SQUARE4, "--id", "1", "--set", "vehicle.mass_kg=-1"], "vehicle.mass_kg"),
    ([SQUARE4], "one of the arguments --id --ids is required"),
])
def test_a_bad_simvehicle_invocation_is_one_line_and_exit_2(argv, words, capsys):
    code = _run(simvehicle_main, argv)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert (code, len(lines)) == (2, 1), err
    assert words in lines[0] and "Traceback" not in err and lines[0].startswith("simvehicle"), lines[0]


def test_log_level_is_any_case_after_any_subcommand():
    from gcs.cli import build_parser
    args = build_parser().parse_args(["scenario", "new", "--agents", "4", "-o", "x.yaml", "--log-level", "debug"])
    assert args.log_level == "DEBUG"
    args = build_parser().parse_args(["topology", "show", "--log-level", "Warning"])
    assert args.log_level == "WARNING"


def test_version_is_the_installed_distributions(capsys):
    from importlib import metadata
    with pytest.raises(SystemExit) as exc:
        gcs_main(["--version"])
    assert exc.value.code == 0
    assert metadata.version("swarmlink") in capsys.readouterr().out
