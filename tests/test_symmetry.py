"""Rotational symmetry of planar targets, the symmetric camera poses, and the feature/target note."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vsrun.errors import FeatureError
from vsrun.sim.scene import TargetSpec, target_pose
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.symmetry import feature_target_note, symmetry_order, symmetry_rotations

QUAD = np.array([[-0.08, -0.05], [0.075, -0.035], [0.05, 0.06], [-0.055, 0.04]])  # conf/target/quad.yaml


def regular(n: int, phase: float = 0.3) -> np.ndarray:
    a = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([np.cos(a), np.sin(a)]) * 0.05 + [0.2, -0.1]


@pytest.mark.parametrize(("corners", "order"), [
    (TargetSpec(width=0.16, height=0.10).local_corners(), 2),  # the rectangle: 180° only
    (QUAD, 1),
    (regular(3), 3), (regular(4), 4), (regular(6), 6),
    (np.array([[0, 0], [2, 0], [3, 1], [1, 1]]), 2),  # a parallelogram: centrally symmetric, no mirror
    (np.array([[0, 0], [2, 0], [1.5, 1], [0.5, 1]]), 1),  # an isosceles trapezoid: a mirror is not a rotation
])
def test_order(corners, order):
    assert symmetry_order(corners) == order
    R = Rotation.from_euler("z", 0.7).as_matrix()[:2, :2]
    assert symmetry_order(corners @ R.T + [3.0, -2.0]) == order  # wherever the target lies


def test_bad_corners():
    with pytest.raises(FeatureError, match="shape"):
        symmetry_order(np.zeros((2, 2)))


def test_symmetric_poses_see_the_same_image():
    """G_k · T sees the corners that T sees, permuted: the same image for a set of points."""
    target = TargetSpec(width=0.16, height=0.10, yaw_deg=30.0)
    local = np.column_stack([target.local_corners(), np.zeros(4), np.ones(4)])
    world = (local @ target_pose(target).T)[:, :3]
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [175.0, 8.0, 20.0], degrees=True).as_matrix()
    T[:3, 3] = [0.52, 0.03, 0.55]
    cam = PinholeCamera.from_fovy(60.0, 640, 480)
    G = symmetry_rotations(world, 2)
    assert np.allclose(G[0], np.eye(4))
    seen = cam.view(T, world)[0]
    other = cam.view(G[1] @ T, world)[0]
    assert not np.allclose(G[1], np.eye(4))
    assert np.allclose(np.sort(seen, axis=0), np.sort(other, axis=0), atol=1e-12)


def test_note_names_a_mismatch_in_one_line():
    assert feature_target_note("s_prime", 2) is None and feature_target_note("tc", 1) is None
    assert feature_target_note("points", 1) is None and feature_target_note("points", 2) is None
    for features, order in (("s_prime", 1), ("s", 2), ("tc", 2)):
        note = feature_target_note(features, order)
        assert note.startswith("warning: ") and "\n" not in note and f"features={features}" in note
