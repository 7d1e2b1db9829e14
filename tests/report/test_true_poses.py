"""`gcs report` reads the vehicles' flight logs: each vehicle's true formation error over the steady window, beside
the agent's figure from its own records (gcs/report/true_poses.py)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.control.formation import formation_error
from gcs.report.cli_report import render_markdown
from gcs.report.figures import FIGURES
from gcs.report.run_data import leader_path, load_run
from gcs.report.true_poses import TruePoses, true_errors
from gcs.mavlink.flight_log import flight_log_path
from gcs.scenario import load_scenario
from gcs.sim.engine import simulate
from gcs.sim.run import run_sim

pytest.importorskip("pyulog")
CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"
DURATION_S = 4.0
NOISY = ("vehicle.noise.position_m=0.05",)


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("noisy")
    sc = load_scenario(CONFIG, NOISY)
    run_sim(sc, DURATION_S, d, str(CONFIG), NOISY)
    return sc, d


def test_the_true_error_is_the_simulated_bodies_not_the_agents_noisy_view(noisy_run):
    sc, d = noisy_run
    run = load_run(d)
    rows = {r.agent_id: r for r in true_errors(run, sc)}
    assert sorted(rows) == list(sc.ids)
    result = simulate(sc, DURATION_S)  # deterministic: the same flight, its true bodies
    dt = result.t[1] - result.t[0]
    for k, a in enumerate(run.agents):
        poses = TruePoses.read(flight_log_path(d, a.id), np.asarray(sc.agent(a.id).spawn_m, float), run.t0_wall)
        t_last = float(a.t_s[a.engaged][-1])
        window = (poses.t_s >= 0.5 * t_last) & (poses.t_s <= t_last)
        ticks = np.rint(poses.t_s[window] / dt).astype(int)
        np.testing.assert_allclose(poses.p[window], result.body_p[ticks, k], atol=0.01)
        want = formation_error(result.body_p[ticks, k], a.offset_m, leader_path(sc, poses.t_s[window]))
        r = rows[a.id]
        assert r.samples == window.sum() > 10
        assert r.steady_max_m == pytest.approx(want.max(), abs=0.01)
        # the agent's records carry 5 cm of position noise: its own figure is the larger, the vehicle's the truth
        assert r.agent_steady_max_m > r.steady_max_m + 0.02


def test_the_report_shows_them_and_says_nothing_of_logs_a_run_does_not_have(noisy_run, tmp_path):
    sc, d = noisy_run
    run = load_run(d)
    md = render_markdown(run, FIGURES, true_errors(run, sc))
    assert "## The vehicles' own logs" in md and md.count("\n| ") >= 1 + sc.n
    bare = tmp_path / "bare"
    run_sim(load_scenario(CONFIG), 1.0, bare, str(CONFIG))
    for log in bare.glob("vehicle_*.ulg"):
        log.unlink()
    assert true_errors(load_run(bare), sc) == []
    assert "own logs" not in render_markdown(load_run(bare), FIGURES, [])


def test_a_cut_or_empty_flight_log_costs_its_vehicle_s_row_not_the_report(tmp_path):
    from gcs.report.cli_report import run_report
    run_sim(load_scenario(CONFIG), 3.0, tmp_path, str(CONFIG))
    flight_log_path(tmp_path, 1).write_bytes(b"")  # a vehicle killed before its header
    data = flight_log_path(tmp_path, 2).read_bytes()
    flight_log_path(tmp_path, 2).write_bytes(data[:200])  # cut inside its definitions
    md = run_report(tmp_path, figures=())[-1].read_text()
    rows = [line.split("|")[1].strip() for line in md.splitlines() if line.startswith("| ") and "|---" not in line]
    assert "3" in rows and "4" in rows and "1" not in rows
