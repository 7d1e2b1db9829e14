"""The real-time cost model `gcs up` consults before a large flight: what the project measured (32 agents keep real
time on its 2-core machine, not on one 1.6x slower; 64 do not), the refusal and its way out."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import main
from gcs.errors import InputError
from gcs.scenario import load_scenario
from gcs.sim.cost_model import HOME_REFERENCE_MS, CostEstimate, check_capacity, reference_ms
import gcs.sim.cost_model as cost_model

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def est(agents: int, slower: float = 1.0, vehicles: int | None = None, cores: int = 2) -> CostEstimate:
    return CostEstimate(agents=agents, vehicles=agents if vehicles is None else vehicles, cores=cores,
                        reference_ms=HOME_REFERENCE_MS * slower)


def test_the_model_says_what_was_measured() -> None:
    assert est(32).holds and est(32).cores_needed == pytest.approx(32 * 0.038)
    assert not est(32, slower=1.6).holds  # the slower machine of issue 31 skipped ticks at 32
    assert not est(64).holds and est(64, cores=4).holds
    assert est(48, vehicles=0).holds  # external vehicles cost their own machine
    assert est(8, slower=10.0).holds  # small swarms are not judged
    assert est(64).largest() == 39 and est(64, slower=2.0).largest() == 19


def test_a_refusal_names_the_numbers_and_the_ways_out() -> None:
    sc = load_scenario(CONFIGS / "swarm32.yaml")
    with pytest.raises(InputError, match=r"32 agents need about 1\.9 of this machine's 2 cores .* --lockstep"):
        check_capacity(sc, 32, force=False, cores=2, measure=lambda sc, repeat, fraction: 480.0)
    assert check_capacity(sc, 32, force=True, cores=2, measure=lambda *a, **k: 1e6) is None  # --force
    called = []
    assert check_capacity(sc, 4, force=False, cores=2, measure=lambda *a, **k: called.append(1)) is None
    assert not called  # a small swarm is not measured
    fine = check_capacity(sc, 32, force=False, cores=2, measure=lambda *a, **k: 300.0)
    assert fine is not None and fine.holds


def test_the_reference_workload_runs_and_scales_a_fraction_up() -> None:
    sc = load_scenario(CONFIGS / "square4.yaml")
    assert 10.0 < reference_ms(sc, repeat=1, fraction=0.02) < 20_000.0


def test_gcs_up_refuses_before_anything_starts(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.setattr(cost_model, "reference_ms", lambda sc, repeat, fraction: 3000.0)  # a machine 10x slower
    run = tmp_path / "run"
    code = main(["up", str(CONFIGS / "swarm32.yaml"), "--run-dir", str(run), "--set", "instance=61"])
    assert code == 2 and not run.exists()
    err = capsys.readouterr().err
    assert "cores in real time" in err and "--lockstep" in err and err.count("\n") == 1
