"""Pixel moments of the segmented target region (eq. 5) against the exact moments of the projected polygon.

The discretisation bound: a pixel whose centre lies farther than half its diagonal from the region's boundary
is wholly inside or wholly outside, so a correct segmentation counts it right, and the midpoint rule errs on
it by at most dA · h²/24 · max|∇²f| (f = x^i y^j, h the pixel size in normalised units). Only the N_b pixels
within half a diagonal of the boundary can be miscounted, each by at most dA · max|f|. So

    |m_ij(pixels) − m_ij(exact)| ≤ N_b dA max|f| + area · h²/24 · max|∇²f|,

and N_b grows as the perimeter in pixels while the area does not: the relative error falls as 1/resolution.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
import pytest

from vsrun.errors import FeatureError
from vsrun.robot.camera_robot import q_to_pose
from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import CameraMount, SceneSpec, TargetSpec, target_corners
from vsrun.sim.world import World
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.estimator import target_plane
from vsrun.vision.features import get_feature_set
from vsrun.vision.moments import image_moments, polygon_moments
from vsrun.vision.region import convexity_defect, jitter_boundary, measure_region, region_margin_px, segment_region

HEADLESS_GL = os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa")
needs_gl = pytest.mark.skipif(not HEADLESS_GL, reason="rendering needs MUJOCO_GL=egl (the Makefile sets it)")

RECTANGLE = TargetSpec(width=0.16, height=0.10, center=[0.55, 0.0, 0.30], yaw_deg=180.0, markers=False)
QUAD = TargetSpec(center=[0.55, 0.0, 0.30], yaw_deg=180.0, markers=False,
                  corners=[[-0.08, -0.05], [0.075, -0.035], [0.05, 0.06], [-0.055, 0.04]])
Q_DES = np.array([0.55, 0.0, 0.5422, 0.0, np.pi, 0.0])  # free camera over the target (conf/robot/camera.yaml)
Q_TILTED = np.array([0.5, 0.03, 0.6222, 0.651375620, 2.989978289, -0.243620858])
RESOLUTIONS = ((80, 60), (160, 120), (320, 240), (640, 480))
ORDERS = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]


def _boundary_distance(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance of each point (K, 2) to the polygon's boundary (N, 2)."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    d = np.full(len(points), np.inf)
    for p, q in zip(a, b, strict=True):
        e = q - p
        u = np.clip(((points - p) @ e) / (e @ e), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(points - (p + u[:, None] * e), axis=1))
    return d


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        crosses = (p[1] > y) != (q[1] > y)
        x_cross = p[0] + (y - p[1]) * (q[0] - p[0]) / np.where(q[1] == p[1], 1.0, q[1] - p[1])
        inside ^= crosses & (x < x_cross)
    return inside


def _pixel_centres(camera: PinholeCamera) -> np.ndarray:
    u, v = np.meshgrid(np.arange(camera.width) + 0.5, np.arange(camera.height) + 0.5)
    return np.column_stack((u.ravel(), v.ravel()))


def moment_bounds(polygon_px: np.ndarray, camera: PinholeCamera, exact_m00: float) -> np.ndarray:
    """The bound of the module docstring for each (i, j) of ``ORDERS`` (normalised units)."""
    centres = _pixel_centres(camera)
    n_b = int(np.count_nonzero(_boundary_distance(centres, polygon_px) <= np.sqrt(0.5)))
    dA = 1.0 / (camera.fx * camera.fy)
    h = 1.0 / min(camera.fx, camera.fy)
    xy = camera.to_normalized(polygon_px)
    r = float(np.abs(xy).max()) + h  # every pixel that counts lies within this box
    bounds = []
    for i, j in ORDERS:
        f_max = r ** (i + j)
        lap_max = (i * (i - 1) + j * (j - 1)) * r ** max(i + j - 2, 0)
        bounds.append(n_b * dA * f_max + exact_m00 * h * h / 24.0 * lap_max)
    return np.array(bounds)


def _raster(polygon_px: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Binary image: pixel centres inside the polygon."""
    return _inside(_pixel_centres(camera), polygon_px).reshape(camera.height, camera.width)


@pytest.mark.parametrize("polygon", [QUAD.corners, RECTANGLE.local_corners()])
def test_rasterised_polygon_moments_within_the_discretisation_bound(polygon):
    # a synthetic view: the target seen obliquely (the polygon in normalised coordinates, skewed)
    xy = polygon @ np.array([[2.6, 0.4], [-0.3, 2.9]]) + [0.05, -0.03]
    errors = []
    for w, h in RESOLUTIONS:
        cam = PinholeCamera.from_fovy(60.0, w, h)
        exact = polygon_moments(xy, order=2).m
        pixel = image_moments(_raster(cam.to_pixels(xy), cam), cam, order=2).m
        err = np.array([abs(pixel[i, j] - exact[i, j]) for i, j in ORDERS])
        bound = moment_bounds(cam.to_pixels(xy), cam, exact[0, 0])
        assert np.all(err <= bound), (w, err, bound)
        errors.append(err[0] / exact[0, 0])
    # the relative area error falls about as 1/resolution (× 8 in resolution: at least × 4 smaller)
    assert errors[-1] < errors[0] / 4, errors


def test_segmentation_reads_blue_dominant_pixels_only():
    image = np.zeros((4, 4, 3), dtype=np.uint8)
    image[..., :] = (240, 240, 230)  # table
    image[1:3, 1:3] = (80, 80, 230)  # target
    image[0, 0] = (200, 30, 200)  # magenta: not the target
    mask = segment_region(image)
    assert mask.sum() == 4 and mask[1:3, 1:3].all()
    assert region_margin_px(mask) == 1.0
    assert region_margin_px(np.zeros((3, 3), dtype=bool)) == -1.0
    with pytest.raises(FeatureError, match="not visible"):
        measure_region(np.zeros((4, 4), dtype=bool), PinholeCamera.from_fovy(60, 4, 4), None)


def _rendered(target: TargetSpec, q: np.ndarray, w: int, h: int, obstacles=()):
    world = World(SceneSpec(target=target, camera=CameraMount(width=w, height=h), obstacles=list(obstacles),
                            robot="camera"))
    world.reset(q)
    return world


@needs_gl
@pytest.mark.parametrize("target", [RECTANGLE, QUAD], ids=["rectangle", "quad"])
@pytest.mark.parametrize("q", [Q_DES, Q_TILTED], ids=["desired", "tilted"])
def test_rendered_region_moments_within_the_bound_at_every_resolution(target, q):
    T_wc = q_to_pose(q)
    corners = target_corners(target)
    errors = []
    for w, h in RESOLUTIONS:
        world = _rendered(target, q, w, h)
        cam = PinholeCamera.from_fovy(60.0, w, h)
        xy, _ = cam.view(T_wc, corners)
        plane = target_plane(T_wc, corners)
        exact = polygon_moments(xy, plane, order=3)
        image = world.render()
        region = measure_region(segment_region(image), cam, plane)
        err = np.array([abs(region.moments.m[i, j] - exact.m[i, j]) for i, j in ORDERS])
        bound = moment_bounds(cam.to_pixels(xy), cam, exact.m[0, 0])
        assert np.all(err <= bound), (w, err, bound)
        errors.append(err[0] / exact.m[0, 0])
        # the colour segmentation against MuJoCo's segmentation buffer (ground truth): they differ only on
        # pixels the boundary crosses
        renderer = mujoco.Renderer(world.model, height=h, width=w)
        renderer.enable_segmentation_rendering()
        renderer.update_scene(world.data, camera=world.model.camera("free_eye").id)
        seg = renderer.render()
        renderer.close()
        truth = (seg[..., 0] == world.model.geom("target_face").id) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM)
        differ = np.flatnonzero((truth != segment_region(image)).ravel())
        centres = _pixel_centres(cam)[differ]
        assert np.all(_boundary_distance(centres, cam.to_pixels(xy)) <= 1.0), w
        world.close()
    assert errors[-1] < errors[0] / 4, errors


@needs_gl
@pytest.mark.parametrize("target", [RECTANGLE, QUAD], ids=["rectangle", "quad"])
def test_rendered_region_features_and_rows_approach_the_exact_ones(target):
    """s_prime (rectangle) and s (quad) of the pixel moments, and their dense rows (eqs. 9–10), converge to
    those of the exact polygon moments of the same view as the resolution grows."""
    name = "s_prime" if target is RECTANGLE else "s"
    fs = get_feature_set(name)
    T_wc = q_to_pose(Q_TILTED)
    corners = target_corners(target)
    gaps = []
    for w, h in RESOLUTIONS[1:]:
        world = _rendered(target, Q_TILTED, w, h)
        cam = PinholeCamera.from_fovy(60.0, w, h)
        xy, _ = cam.view(T_wc, corners)
        plane = target_plane(T_wc, corners)
        exact = fs.evaluate(polygon=xy, plane=plane)
        pixel = fs.evaluate_moments(measure_region(segment_region(world.render()), cam, plane).moments)
        world.close()
        scale = np.abs(exact.s) + 1e-3
        gaps.append((np.max(np.abs(pixel.s - exact.s) / scale), np.max(np.abs(pixel.L - exact.L))
                     / np.abs(exact.L).max()))
    assert gaps[-1][0] < 0.02 and gaps[-1][1] < 0.02, gaps
    assert gaps[-1][0] < gaps[0][0] and gaps[-1][1] < gaps[0][1], gaps


@needs_gl
def test_an_obstacle_in_the_line_of_sight_hides_part_of_the_region():
    # a sphere between the camera and the target centre, its silhouette inside the target's
    radius, distance = 0.02, Q_DES[2] - 0.42
    sphere = ObstacleSpec(radius, [[0.0, 0.55, 0.0, 0.42]])
    clear = _rendered(RECTANGLE, Q_DES, 320, 240)
    hidden = _rendered(RECTANGLE, Q_DES, 320, 240, [sphere])
    cam = PinholeCamera.from_fovy(60.0, 320, 240)
    a_clear = measure_region(segment_region(clear.render()), cam, None).moments.m[0, 0]
    a_hidden = measure_region(segment_region(hidden.render()), cam, None).moments.m[0, 0]
    # the sphere's silhouette: a disc of angular radius asin(r/d), radius tan(that) in normalised units
    disc = np.pi * radius**2 / (distance**2 - radius**2)
    assert a_clear - a_hidden == pytest.approx(disc, rel=0.03)


@pytest.mark.parametrize("polygon", [QUAD.corners, RECTANGLE.local_corners()])
def test_a_convex_region_misses_no_hull_pixel_and_a_bite_is_counted(polygon):
    cam = PinholeCamera.from_fovy(60.0, 160, 120)
    xy = polygon @ np.array([[2.6, 0.4], [-0.3, 2.9]]) + [0.05, -0.03]
    mask = _raster(cam.to_pixels(xy), cam)
    assert convexity_defect(mask) == 0
    holed = mask.copy()
    holed[55:60, 75:80] = False  # a hole inside
    assert convexity_defect(holed) == 25
    bitten = mask.copy()
    rows = np.flatnonzero(mask.any(axis=1))
    bitten[rows[len(rows) // 2] - 3: rows[len(rows) // 2] + 3, : mask.argmax(axis=1)[rows[len(rows) // 2]] + 4] = False
    assert convexity_defect(bitten) > 10  # a notch in the side


def test_edge_noise_moves_each_ring_of_the_edge_as_often_as_its_distance_says():
    """Ring k inside (outside) the edge of a 60 × 40 px rectangle leaves (joins) with probability Φ(−(k − ½)/σ);
    σ = 0 leaves the mask as it is; the area is unbiased."""
    from math import erf, sqrt

    mask = np.zeros((80, 100), dtype=bool)
    mask[20:60, 20:80] = True
    rng = np.random.default_rng(5)
    assert jitter_boundary(mask, 0.0, rng) is mask
    sigma, n = 0.5, 200
    noisy = np.array([jitter_boundary(mask, sigma, rng) for _ in range(n)])
    phi = lambda z: 0.5 * (1.0 + erf(z / sqrt(2.0)))  # noqa: E731
    inner1 = np.zeros_like(mask)
    inner1[20:60, 20:80] = True
    inner1[21:59, 21:79] = False
    outer1 = np.zeros_like(mask)
    outer1[19:61, 20:80] = True
    outer1[20:60, 19:81] = True
    outer1[20:60, 20:80] = False
    inner2 = np.zeros_like(mask)
    inner2[21:59, 21:79] = True
    inner2[22:58, 22:78] = False
    for ring, flipped, k in ((inner1, ~noisy, 1), (outer1, noisy, 1), (inner2, ~noisy, 2)):
        rate = flipped[:, ring].mean()
        p = phi(-(k - 0.5) / sigma)
        assert rate == pytest.approx(p, abs=4 * sqrt(p * (1 - p) / (n * ring.sum())) + 1e-4), (k, rate, p)
    assert not (noisy[:, :17].any() or noisy[:, :, :17].any())  # beyond ⌈3σ + ½⌉ = 2 rings nothing moves
    area = noisy.sum(axis=(1, 2)) - mask.sum()
    assert abs(area.mean()) < 4 * area.std() / sqrt(n)
