"""Frames against known values (docs/px4-mavlink.md §4.2-4.3) and round trips."""
from __future__ import annotations

import numpy as np
import pytest

from gcs.control.frames import (
    enu_to_ned,
    euler_enu_to_ned,
    euler_to_quat,
    flu_to_frd,
    ned_to_enu,
    quat_enu_flu_to_ned_frd,
    quat_ned_frd_to_enu_flu,
    quat_to_euler,
    rotation_matrix,
)

T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]], float)
B = np.diag([1.0, -1.0, -1.0])
RNG = np.random.default_rng(7)
RANDOM_ETA = np.column_stack([RNG.uniform(-np.pi, np.pi, 200), RNG.uniform(-1.4, 1.4, 200), RNG.uniform(-np.pi, np.pi, 200)])


def _same_rotation(q1: np.ndarray, q2: np.ndarray) -> None:
    dots = np.abs(np.sum(q1 * q2, axis=-1))
    np.testing.assert_allclose(dots, 1.0, atol=1e-9)


def test_enu_ned_known_values_and_round_trip() -> None:
    np.testing.assert_allclose(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])  # (N, E, D) = (y, x, -z)
    v = RNG.normal(size=(50, 3))
    np.testing.assert_allclose(ned_to_enu(enu_to_ned(v)), v)
    np.testing.assert_allclose(flu_to_frd([0.1, 0.2, 0.3]), [0.1, -0.2, -0.3])


def test_px4_check_value_euler_to_quaternion() -> None:
    # §4.3: (10 deg, -5 deg, 90 deg) NED/FRD -> [0.70106, 0.09230, 0.03084, 0.70643] (MAVSDK and pymavlink)
    q = euler_to_quat(np.radians([10.0, -5.0, 90.0]))
    np.testing.assert_allclose(q, [0.70106, 0.09230, 0.03084, 0.70643], atol=5e-5)
    np.testing.assert_allclose(quat_to_euler(q), np.radians([10.0, -5.0, 90.0]), atol=1e-9)


@pytest.mark.parametrize(
    "eta_enu, q_ned",
    [
        ([0.0, 0.0, 0.0], [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]),  # facing East = NED yaw +90 deg
        ([0.0, 0.0, np.pi / 2], [1.0, 0.0, 0.0, 0.0]),  # facing North = NED identity
    ],
)
def test_level_attitudes_enu_to_ned(eta_enu, q_ned) -> None:
    _same_rotation(quat_enu_flu_to_ned_frd(euler_to_quat(np.array(eta_enu))), np.array(q_ned))


def test_quaternion_conversion_is_T_R_B_and_self_inverse() -> None:
    q_enu = euler_to_quat(RANDOM_ETA)
    q_ned = quat_enu_flu_to_ned_frd(q_enu)
    r_ned = rotation_matrix(quat_to_euler(q_ned))
    np.testing.assert_allclose(r_ned, T @ rotation_matrix(RANDOM_ETA) @ B, atol=1e-9)
    np.testing.assert_allclose(quat_ned_frd_to_enu_flu(q_ned), q_enu, atol=1e-12)


def test_euler_conversion_agrees_with_quaternion_conversion() -> None:
    via_q = quat_enu_flu_to_ned_frd(euler_to_quat(RANDOM_ETA))
    via_euler = euler_to_quat(euler_enu_to_ned(RANDOM_ETA))
    _same_rotation(via_q, via_euler)


def test_quaternion_euler_round_trip() -> None:
    np.testing.assert_allclose(quat_to_euler(euler_to_quat(RANDOM_ETA)), RANDOM_ETA, atol=1e-9)
