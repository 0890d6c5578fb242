"""The pass generators' shared geometry against brute force: segment distances, uniform surface points on a
capsule (on its surface, outward, lateral share by area), the table test, the orthonormal completion."""

from __future__ import annotations

import numpy as np

from vsrun.campaign.geometry import in_table, orthonormal, segment_distances, surface_point, unit


def test_segment_distances_match_a_dense_sampling_of_the_segment():
    rng = np.random.default_rng(3)
    ends = rng.normal(size=(4, 2, 3))
    points = rng.normal(size=(5, 3))
    samples = ends[:, :1] + np.linspace(0.0, 1.0, 20001)[None, :, None] * (ends[:, 1:] - ends[:, :1])  # (4, S, 3)
    brute = np.linalg.norm(points[:, None, None] - samples[None], axis=-1).min(axis=-1)
    np.testing.assert_allclose(segment_distances(points, ends), brute, atol=1e-4)


def test_surface_points_lie_on_the_capsule_and_point_outwards():
    rng = np.random.default_rng(4)
    ends, R = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.4]]), 0.05
    lateral = 0
    for _ in range(2000):
        foot, n = surface_point(rng, ends, R)
        S = foot + R * n
        assert abs(np.linalg.norm(n) - 1.0) < 1e-12
        assert abs(segment_distances(S, ends[None])[0] - R) < 1e-12  # on the surface
        assert segment_distances(S + 1e-3 * n, ends[None])[0] > R  # n points out
        lateral += 0.0 < foot[2] < 0.4
    share = 2.0 * 0.4 / (2.0 * 0.4 + 4.0 * R)  # lateral area 2πRL of the whole 2πRL + 4πR²
    assert abs(lateral / 2000 - share) < 0.03


def test_in_table_and_orthonormal():
    table = (np.array([0.5, 0.0, 0.3]), np.array([0.2, 0.3, 0.02]))
    assert in_table(np.array([0.6, 0.1, 0.31]), table, 0.0)
    assert not in_table(np.array([0.6, 0.1, 0.4]), table, 0.0)
    assert in_table(np.array([0.6, 0.1, 0.4]), table, 0.1)
    assert not in_table(np.zeros(3), None, 1.0)
    for n in (np.array([1.0, 0.0, 0.0]), unit(np.array([0.3, -0.2, 0.9]))):
        u, w = orthonormal(n)
        np.testing.assert_allclose(np.stack([n, u, w]) @ np.stack([n, u, w]).T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(np.cross(n, u), w, atol=1e-12)
