"""Depth-space distances (vsrun.safety.depth_space): the capsule-distance kernel against its reference, the
shadows' distances against the truth on a scene whose readings are known in closed form, the region of
interest against brute force."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun import jit
from vsrun.safety.depth_space import (
    closest_shadows,
    far_range,
    robot_pixels,
    shadows,
    surface_distances,
    surface_distances_numpy,
    tiles_near,
)
from vsrun.sensing.depth import depth_geometry
from vsrun.sensing.params import SensingParams


def test_surface_distance_kernel_equals_its_reference():
    if jit.kernel_of(surface_distances) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(3)
    ends, axes = rng.normal(size=(8, 2, 3)), rng.normal(size=(200, 2, 3))
    axes[::5, 1] = axes[::5, 0]  # spheres
    axes[1::7, 1] = axes[1::7, 0] + (ends[0, 1] - ends[0, 0])  # parallel to a robot axis
    radii, capsule_radii = rng.random(200) * 0.05, rng.random(8) * 0.1
    got, want, loops = np.empty((200, 8)), np.empty((200, 8)), np.empty((200, 8))
    surface_distances(ends, capsule_radii, axes, radii, got)
    surface_distances_numpy(ends, capsule_radii, axes, radii, want)
    surface_distances.py_func(ends, capsule_radii, axes, radii, loops)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(loops, want, rtol=0, atol=1e-12)


# the camera 2.5 m from a sphere of 0.1 m; a robot capsule beside the sphere, and one behind it (occluded)
PARAMS = SensingParams(kind="depth", camera_position=(2.5, 0.0, 0.5), camera_look_at=(0.0, 0.0, 0.5), width=160,
                       height=120, depth_noise_per_m=0.0, invalid_share=0.0)
CENTRE, RADIUS = np.array([0.0, 0.0, 0.5]), 0.1


def _sphere_readings(geometry):
    """Exact ranges of the sphere along every pixel ray (inf where the ray misses it)."""
    d, oc = geometry.directions, geometry.origin - CENTRE
    b = d @ oc
    disc = b * b - (oc @ oc - RADIUS**2)
    hit = disc >= 0.0
    ranges = np.full(d.shape[0], np.inf)
    ranges[hit] = -b[hit] - np.sqrt(disc[hit])
    return ranges


def _true_distance(ends, capsule_radii):
    out = np.empty((1, len(capsule_radii)))
    surface_distances(ends, capsule_radii, np.array([[CENTRE, CENTRE]]), np.array([RADIUS]), out)
    return out[0]


@pytest.mark.parametrize("gap", [0.02, 0.1, 0.3])
def test_shadow_distance_is_never_larger_than_the_truth_and_within_the_footprint_of_it(gap):
    g = depth_geometry(PARAMS)
    ranges = _sphere_readings(g)
    seen = np.isfinite(ranges)
    # beside the sphere, across the view (y): nothing of it hides the capsule
    ends = np.array([[[0.0, 0.1 + gap + 0.05, 0.3], [0.0, 0.1 + gap + 0.05, 0.7]]])
    capsule_radii = np.array([0.05])
    far = far_range(g.origin, ends, capsule_radii)
    axes, radii = shadows(g.origin, g.directions[seen], ranges[seen], far, g.pixel_angle)
    _, sensed = closest_shadows(ends, capsule_radii, axes, radii)
    true = _true_distance(ends, capsule_radii)
    footprint = far * np.tan(g.pixel_angle)
    assert sensed[0] <= true[0] + 1e-12
    assert sensed[0] >= true[0] - 2.0 * footprint - 2e-3  # the frustum's radius, and the pixel spacing's part


def test_the_occluded_space_behind_the_obstacle_counts_as_occupied():
    g = depth_geometry(PARAMS)
    ranges = _sphere_readings(g)
    seen = np.isfinite(ranges)
    ends = np.array([[[-0.3, 0.0, 0.45], [-0.3, 0.0, 0.55]]])  # right behind the sphere, seen from the camera
    capsule_radii = np.array([0.05])
    axes, radii = shadows(g.origin, g.directions[seen], ranges[seen], far_range(g.origin, ends, capsule_radii),
                          g.pixel_angle)
    _, sensed = closest_shadows(ends, capsule_radii, axes, radii)
    assert _true_distance(ends, capsule_radii)[0] > 0.14
    assert sensed[0] < 0.0  # inside the shadow: what the sphere hides may touch it


def test_robot_pixels_are_those_on_the_capsules():
    ends, capsule_radii = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]]), np.array([0.1])
    points = np.array([[0.1, 0.0, 0.5], [0.0, 0.105, 0.2], [0.2, 0.0, 0.5], [0.0, 0.0, 1.15]])
    assert robot_pixels(points, ends, capsule_radii, np.full(4, 0.01)).tolist() == [True, True, False, False]


def test_tiles_left_out_hold_no_ray_within_reach_of_the_robot():
    g = depth_geometry(PARAMS)
    ends = np.array([[[0.0, -0.2, 0.2], [0.0, 0.2, 0.9]], [[0.0, 0.2, 0.9], [0.3, 0.4, 1.0]]])
    capsule_radii, reach = np.array([0.06, 0.05]), 0.3
    near = tiles_near(g.origin, g.tile_directions, g.tile_angle, ends, capsule_radii, reach)
    assert 0 < near.sum() < near.size
    far = far_range(g.origin, ends, capsule_radii, reach)
    out = np.empty((0, 2))
    for t in np.flatnonzero(~near):
        pixels = g.tile_pixels[g.tile_start[t]: g.tile_start[t + 1]]
        rays = np.empty((pixels.size, 2, 3))
        rays[:, 0], rays[:, 1] = g.origin, g.origin + far * g.directions[pixels]
        out = np.empty((pixels.size, 2))
        surface_distances(ends, capsule_radii, rays, np.zeros(pixels.size), out)
        assert out.min() > reach
    assert out.size
