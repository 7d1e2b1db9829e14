"""A host's agents solved in one vectorised call give what each agent's own call gives (eqs. 8, 13-15, 19)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gcs.agent.batch import LawInputs, solve, solve_many
from gcs.agent.neighbours import ExtrapolationLimits, NeighbourInputs
from gcs.control.formation import FormationParams
from gcs.scenario import load_scenario

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _params(config: str) -> FormationParams:
    sc = load_scenario(CONFIGS / config)
    c = sc.control
    return FormationParams(sc.agent(sc.ids[0]).vehicle.model, c.observer, c.position_gains, c.limits, c.yaw_rad,
                           1.0 / c.rate_hz, c.observer_order, c.feedforward)


def _law(rng: np.random.Generator, k: int, params: FormationParams) -> LawInputs:
    v3 = lambda s=1.0: rng.normal(0.0, s, 3)  # noqa: E731
    m = max(k, 1)
    w = rng.uniform(0.5, 2.0, m) * (rng.random(m) > 0.3) if k else np.zeros(1)
    nbr = NeighbourInputs.of(rng.normal(0, 3, (m, 3)), rng.normal(0, 1, (m, 3)), rng.normal(0, 0.5, (m, 3)),
                             rng.normal(0, 3, (m, 3)), w, 100.0 - rng.uniform(-0.01, 0.05, m), int(np.count_nonzero(w)))
    carry = ExtrapolationLimits(0.01, 0.04) if rng.random() > 0.3 else ExtrapolationLimits()  # with delay compensation and without
    return LawInputs(p=v3(3) + [0, 0, 3], v=v3(), p_hat=v3(3), v_hat=v3(), a_hat=v3(0.3), offset=v3(2), nbr=nbr,
                     now_wall=100.0 + rng.uniform(0, 0.002), extrapolation=carry, b=float(rng.choice([0.0, 1.0])),
                     p0=v3(3), v0=v3(), u0=v3(0.3), engaged=bool(rng.random() > 0.2),
                     lead_s=float(rng.uniform(0, 0.05)), params=params)


def test_one_call_for_many_agents_equals_one_call_each():
    rng = np.random.default_rng(3)
    order2, order3 = _params("square4.yaml"), _params("ring16.yaml")
    slow = replace(order2, position_gains=replace(order2.position_gains, k1=order2.position_gains.k1 * 0.5))
    laws = [_law(rng, k, p) for k, p in zip([1, 2, 0, 3, 2, 1, 5, 2, 1, 2], [order2, order2, order2, order3, order3,
                                                                             slow, order2, order3, order2, order2])]
    together, alone = solve_many(laws), [solve(law) for law in laws]
    assert len(together) == len(laws)
    for a, b in zip(together, alone):
        for x, y in ((a.p_hat, b.p_hat), (a.v_hat, b.v_hat), (a.a_hat, b.a_hat), (a.setpoint.eta_d, b.setpoint.eta_d),
                     (a.setpoint.thrust, b.setpoint.thrust), (a.setpoint.force_n, b.setpoint.force_n)):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
            assert np.shape(x) == np.shape(y)


def test_the_status_lines_percentile_is_numpys():
    from gcs.agent.reporting import percentile
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 50, 100):
        x = list(rng.normal(10.0, 1.0, n))
        assert abs(percentile(x, 99.0) - np.percentile(x, 99)) < 1e-12
