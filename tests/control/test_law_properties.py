"""The laws' own properties, term by term, so that a flipped sign or a swapped gain fails (mutation testing of
gcs/control found these terms unpinned): the TSMC command enforces its reaching law (eq. 15), the thrust and
attitude reference realise the force (eq. 19), and the limits keep the force in the tilt cone and thrust range."""
from __future__ import annotations

import numpy as np
import pytest

from gcs.control.frames import rotation_matrix
from gcs.control.position import ThrustLimits, attitude_reference, limit_force
from gcs.control.quadrotor import QuadrotorParams
from gcs.control.tsmc import TsmcGains, sat, surface, tsmc_command

GAINS = TsmcGains(alpha=1.7, beta=0.6, k1=3.0, k2=0.8, eps=0.02)  # no two alike: a swap shows


@pytest.mark.parametrize("e1, e2", [(0.3, -0.2), (-1.5, 2.0), (2.0, 1.0), (-0.01, 0.4), (0.0, -3.0)])
def test_the_command_enforces_the_reaching_law(e1, e2):
    """e1' = e2, e2' = command: then ds/dt = -k1 s - k2 sat(s) (eq. 15), inside and outside |s| < 1."""
    cmd = tsmc_command(e1, e2, GAINS)
    dt = 1e-7
    s0, _ = surface(e1, e2, GAINS)
    s1, _ = surface(e1 + dt * e2, e2 + dt * cmd, GAINS)
    want = -GAINS.k1 * s0 - GAINS.k2 * sat(s0)
    assert (s1 - s0) / dt == pytest.approx(want, rel=1e-4, abs=1e-6)


def test_the_reaching_law_shrinks_s_at_the_rate_of_both_gains():
    """Integrated: |s| falls as e^(-k1 t) only once |s| < 1, faster than k1 alone from far (the k2 sat term)."""
    e1, e2, dt = 3.0, 4.0, 1e-4
    s_start, _ = surface(e1, e2, GAINS)
    for _ in range(2000):  # 0.2 s
        e1, e2 = e1 + dt * e2, e2 + dt * tsmc_command(e1, e2, GAINS)
    s_end, _ = surface(e1, e2, GAINS)
    # ds/dt = -k1 s - k2 for s > 1: s(t) = (s0 + k2/k1) e^(-k1 t) - k2/k1
    want = (s_start + GAINS.k2 / GAINS.k1) * np.exp(-GAINS.k1 * 0.2) - GAINS.k2 / GAINS.k1
    assert s_end == pytest.approx(want, rel=1e-3)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.4])
def test_the_thrust_and_attitude_reference_realise_the_force(yaw):
    """eq. 19: u_T R(eta_d) e3 = u_p, for a force with every component non-zero."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        u = np.array([rng.uniform(-4, 4), rng.uniform(-4, 4), rng.uniform(5, 20)])
        u_t, eta = attitude_reference(u, np.array(yaw))
        assert u_t == pytest.approx(np.linalg.norm(u))
        np.testing.assert_allclose(u_t * rotation_matrix(eta) @ np.array([0.0, 0.0, 1.0]), u, atol=1e-9)
        assert eta[2] == pytest.approx(yaw)


def test_the_limits_keep_the_force_in_the_tilt_cone_and_the_thrust_range():
    params, limits = QuadrotorParams(), ThrustLimits(max_tilt_rad=np.radians(30.0), min_thrust_fraction=0.1,
                                                     max_thrust_fraction=0.9)
    f_max = params.max_thrust_n
    rng = np.random.default_rng(4)
    for _ in range(200):
        u = rng.normal(0, 1, 3) * np.array([1.5, 1.5, 1.0]) * f_max
        out = limit_force(u, params, limits)
        horizontal, uz = np.hypot(out[0], out[1]), out[2]
        assert 0.1 * f_max - 1e-9 <= uz <= 0.9 * f_max + 1e-9
        assert horizontal <= uz * np.tan(np.radians(30.0)) + 1e-9  # the tilt cone
        assert np.linalg.norm(out) <= 0.9 * f_max + 1e-9  # the thrust range, the horizontal part cut first
        if np.hypot(u[0], u[1]) > 1e-6:  # the horizontal direction is kept
            assert out[0] * u[1] - out[1] * u[0] == pytest.approx(0.0, abs=1e-6) and np.dot(out[:2], u[:2]) >= 0
    inside = np.array([0.5, -0.4, 0.5 * f_max])
    np.testing.assert_allclose(limit_force(inside, params, limits), inside)  # nothing to cut: unchanged
    near_top = np.array([0.3, 0.4, 0.88]) * f_max  # the thrust range binds before the cone
    out = limit_force(near_top, params, limits)
    assert np.linalg.norm(out) == pytest.approx(0.9 * f_max) and out[2] == pytest.approx(0.88 * f_max)
