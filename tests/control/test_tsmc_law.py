import numpy as np
import pytest

from gcs.control.tsmc import TsmcGains, sat, surface, tsmc_command

G = TsmcGains(alpha=2.0, beta=0.5, k1=5.0, k2=0.5, eps=3e-2)


def test_sat_is_eq16():
    np.testing.assert_allclose(sat(np.array([-3, -1, 0.2, 1, 4.0])), [-1, -1, 0.2, 1, 1])


def test_smooth_surface_equals_paper_far_from_zero():
    e = np.array([-2.0, -0.5, 0.5, 2.0])
    s, _ = surface(e, np.zeros(4), G)
    np.testing.assert_allclose(s, G.alpha * np.abs(e) ** G.beta * np.sign(e), rtol=3e-3)


def test_surface_derivative_is_exact():
    e = np.linspace(-1, 1, 41)
    h = 1e-6
    _, d = surface(e, 0.0, G)
    num = (surface(e + h, 0.0, G)[0] - surface(e - h, 0.0, G)[0]) / (2 * h)
    np.testing.assert_allclose(d, num, rtol=1e-5, atol=1e-6)


def test_command_is_finite_at_zero_error():
    assert np.all(np.isfinite(tsmc_command(np.zeros(3), np.ones(3), G)))


@pytest.mark.parametrize("e0", [-3.0, -0.2, 0.05, 1.0, 3.0])
def test_double_integrator_reaches_zero(e0):
    # e'' = command: s -> 0 then e -> 0; near-finite-time (sqrt(3)/(a(1-b)) = 1.73 s for 3 m)
    e, ed, dt = e0, 0.0, 1e-3
    for _ in range(int(5.0 / dt)):
        ed += dt * float(tsmc_command(e, ed, G))
        e += dt * ed
    assert abs(e) < 2e-3 and abs(ed) < 1e-2


@pytest.mark.parametrize("bad", [dict(beta=1.0), dict(beta=0.0), dict(alpha=-1.0), dict(k1=0.0), dict(eps=0.0)])
def test_gains_validation(bad):
    with pytest.raises(ValueError):
        TsmcGains(**bad)
