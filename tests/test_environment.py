"""Capsule–box distances of the environment: the compiled kernel against its numpy reference."""

import numpy as np
import pytest

from vsrun import jit
from vsrun.safety import environment as env
from vsrun.safety.environment import PLANE_DEPTH, Box, BoxDistances, capsule_box_distances_numpy


def random_boxes(rng, n):
    boxes = [Box(f"b{i}", rng.normal(scale=0.3, size=3), np.linalg.qr(rng.normal(size=(3, 3)))[0],
                 rng.uniform(0.05, 0.4, 3)) for i in range(n)]
    boxes.append(Box("axis-aligned", np.array([0.5, 0.0, 0.15]), np.eye(3), np.array([0.2, 0.3, 0.15])))
    boxes.append(Box("plane", np.array([0.0, 0.0, -PLANE_DEPTH]), np.eye(3), np.array([np.inf, np.inf, PLANE_DEPTH])))
    return boxes


@pytest.mark.parametrize("reach", [np.inf, 0.15])
def test_capsule_boxes_kernel_equals_numpy(reach):
    if jit.kernel_of(env._capsule_boxes) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(7)
    boxes = random_boxes(rng, 4)
    for trial in range(200):
        K = int(rng.integers(1, 9))
        ends = rng.normal(scale=0.4, size=(K, 2, 3))
        if trial % 5 == 0:  # an axis through the first box's centre: a contact, normal along the box's z axis
            ends[0] = boxes[0].center + np.array([[-0.5, 0.1, 0.0], [0.5, -0.1, 0.0]])
        radii = rng.uniform(0.02, 0.08, K)
        got = BoxDistances(boxes, K)
        near = got.update(ends, radii, reach)
        refs = [capsule_box_distances_numpy(ends, radii, box, reach) for box in boxes]
        assert near == np.argwhere(np.array([ref[0] for ref in refs]) < reach).tolist()
        for b, box in enumerate(boxes):
            d, normal, point = refs[b]
            np.testing.assert_allclose(got.distance[b], d, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(got.normal[b], normal, rtol=1e-12, atol=1e-15)
            # An axis into the box has a whole piece of closest points (gap 0): which one the candidates'
            # rounding picks may differ, so there the kernel's point is only checked to be one of them.
            contact = d <= -radii + 1e-12
            np.testing.assert_allclose(got.point[b][~contact], point[~contact], rtol=1e-12, atol=1e-15)
            local = (got.point[b][contact] - box.center) @ box.R
            assert (np.abs(local) <= box.half + 1e-12).all()


def test_axis_parallel_to_a_face_gives_the_same_distance():
    """A capsule parallel to a face of the axis-aligned table: the distance is flat along it, so only the
    distance (not which of the tied points) is asserted."""
    if jit.kernel_of(env._capsule_boxes) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    table = Box("table", np.array([0.5, 0.0, 0.15]), np.eye(3), np.array([0.2, 0.3, 0.15]))
    ends = np.array([[[0.8, 0.1, 0.0], [0.8, 0.1, 0.5]], [[0.6, -0.1, 0.4], [0.9, -0.1, 0.4]],
                     [[0.0, 0.0, 0.0], [0.0, 0.0, 0.3]]])
    radii = np.full(3, 0.05)
    got = BoxDistances([table], 3)
    got.update(ends, radii, 0.15)
    ref = capsule_box_distances_numpy(ends, radii, table, 0.15)
    np.testing.assert_allclose(got.distance[0], ref[0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(got.distance[0][:2], [0.05, 0.05], atol=1e-12)
