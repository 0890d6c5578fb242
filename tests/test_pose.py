"""The final pose error modulo the target's symmetry."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vsrun.episode.pose import pose_error
from vsrun.vision.symmetry import symmetry_rotations

CORNERS = np.array([[0.47, -0.05, 0.3], [0.63, -0.05, 0.3], [0.63, 0.05, 0.3], [0.47, 0.05, 0.3]])


def pose(euler_deg, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    T[:3, 3] = t
    return T


DES = pose([180.0, 0.0, 0.0], [0.55, 0.0, 0.5422])


@pytest.mark.parametrize("deg", [1e-7, 0.5, 30.0, 90.0, 179.0, 180.0])
def test_rotation_error_is_the_angle(deg):
    T = DES.copy()
    T[:3, :3] = DES[:3, :3] @ Rotation.from_rotvec(np.radians(deg) * np.array([0.0, 0.6, 0.8])).as_matrix()
    goals = symmetry_rotations(CORNERS, 1) @ DES
    position, rotation = pose_error(T, goals)
    assert position == pytest.approx(0.0, abs=1e-15) and rotation == pytest.approx(deg, rel=1e-9)


def test_symmetric_goal_is_no_error_but_another_target_says_180():
    half_turn = DES @ pose([0.0, 0.0, 180.0], [0, 0, 0])  # about the optical axis, over the centre
    assert pose_error(half_turn, symmetry_rotations(CORNERS, 2) @ DES) == pytest.approx((0.0, 0.0), abs=1e-12)
    position, rotation = pose_error(half_turn, symmetry_rotations(CORNERS, 1) @ DES)
    assert position == pytest.approx(0.0, abs=1e-12) and rotation == pytest.approx(180.0)


def test_position_error():
    T = DES.copy()
    T[:3, 3] += [0.003, -0.004, 0.0]
    assert pose_error(T, symmetry_rotations(CORNERS, 2) @ DES) == pytest.approx((0.005, 0.0), abs=1e-12)
