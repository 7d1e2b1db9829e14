import contextlib
import importlib.util
import io
import json
import shutil
import struct
import sys
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.report.cli_report import REPORT_DIR, REPORT_MD, run_report
from gcs.report.figures import FIGURES, INSTALL_HINT, PlotDependencyError, positions_at, shape_instants, FigureStyle
from gcs.report.run_data import ReportError, load_run, load_scenario_of_run
from gcs.report.summary import format_table
from gcs.scenario import load_scenario
from gcs.sim.run import run_sim

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
DURATION_S = 4.0
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_WIDTH, MIN_HEIGHT, MIN_BYTES = 400, 300, 10_000
needs_matplotlib = pytest.mark.skipif(importlib.util.find_spec("matplotlib") is None,
                                      reason="figures need matplotlib: pip install -e '.[plot]'")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    run_sim(load_scenario(CONFIG), DURATION_S, d, str(CONFIG))
    return d


@pytest.fixture(scope="module")
def written(run_dir):
    """`gcs report` on the run, once for the module (drawing the figures is most of this file's time): the files it
    wrote and what it printed."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["report", str(run_dir)]) == 0
    return sorted((run_dir / REPORT_DIR).iterdir()), out.getvalue()


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


@needs_matplotlib
def test_every_figure_is_a_sensible_png(run_dir, written):
    files, _ = written
    assert [p.name for p in files] == sorted([f.filename for f in FIGURES] + [REPORT_MD])
    for spec in FIGURES:
        path = run_dir / REPORT_DIR / spec.filename
        width, height = png_size(path)
        assert width >= MIN_WIDTH and height >= MIN_HEIGHT, (spec.filename, width, height)
        assert path.stat().st_size > MIN_BYTES, spec.filename


@needs_matplotlib
def test_report_md_links_every_figure_and_holds_the_summary_table(run_dir, written):
    md = (run_dir / REPORT_DIR / REPORT_MD).read_text()
    for spec in FIGURES:
        assert f"]({spec.filename})" in md
    summary = json.loads((run_dir / "summary.json").read_text())
    assert format_table(summary) in md
    assert ("PASSED" if summary["passed"] else "FAILED") in md


def test_series_agree_with_summary_metrics(run_dir):
    run = load_run(run_dir)
    assert [a.id for a in run.agents] == [1, 2, 3, 4] and run.has_start
    for a, row in zip(run.agents, run.summary["agents"]):
        t = a.t_s[a.engaged]
        steady = t >= 0.5 * t[-1]
        err = np.linalg.norm(a.formation_error[a.engaged], axis=1)[steady]
        np.testing.assert_allclose(err.max(), row["steady_max_m"], rtol=1e-9)
        np.testing.assert_allclose(np.sqrt(np.mean(a.observer_error[a.engaged][steady] ** 2)), row["observer_rms_m"], rtol=1e-9)


def test_shape_instants_span_the_engaged_flight_and_positions_are_nearest_in_time(run_dir):
    run = load_run(run_dir)
    ts = shape_instants(run, FigureStyle(shape_instants=3))
    assert len(ts) == 3 and ts[0] == run.agents[0].t_s[0] and ts[-1] == run.agents[0].t_s[-1]
    k = 17
    np.testing.assert_array_equal(positions_at(run, float(run.agents[0].t_s[k]) + 1e-4), [a.p[k] for a in run.agents])


def test_overrides_recorded_by_gcs_up_are_applied(run_dir, tmp_path):
    up = tmp_path / "up"
    shutil.copytree(run_dir, up)
    (up / "meta.json").write_text(json.dumps({"t0_wall": 0.0, "overrides": ["leader.trajectory.radius_m=2.5"]}))
    assert load_scenario_of_run(up).leader.trajectory.radius_m == 2.5


@needs_matplotlib
def test_cli_report_says_what_it_wrote(written):
    _, out = written
    assert REPORT_MD in out and all(f.filename in out for f in FIGURES)


def test_cli_report_on_a_non_run_directory_exits_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "summary.json" in capsys.readouterr().err
    with pytest.raises(ReportError):
        load_run(tmp_path)


@pytest.fixture
def no_matplotlib(monkeypatch):
    """As if matplotlib were not installed: every matplotlib module import fails."""
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")] + ["matplotlib"]:
        monkeypatch.setitem(sys.modules, name, None)


def test_missing_matplotlib_says_how_to_install_and_writes_nothing(run_dir, tmp_path, no_matplotlib, capsys):
    fresh = tmp_path / "fresh"
    shutil.copytree(run_dir, fresh, ignore=shutil.ignore_patterns(REPORT_DIR))
    with pytest.raises(PlotDependencyError, match="pip install"):
        run_report(fresh)
    assert main(["report", str(fresh)]) == 2
    err = capsys.readouterr().err
    assert "matplotlib" in err and INSTALL_HINT in err
    assert not (fresh / REPORT_DIR).exists()
