"""Pinhole camera and eq. (3); also the moving-camera finite-difference harness the vision tests share.

The harness moves a real pinhole camera: the camera pose becomes T · exp(h ξ^) (twist ξ = (v, ω) in its
own frame), so a static point P (old camera frame) is R^T (P − t) in the new camera frame, with
(R, t) = exp(h ξ^). Re-projecting and recomputing a feature at ±h gives the central difference of ṡ,
which must equal L ξ (eq. 2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from vsrun import jit
from vsrun.errors import FeatureError
from vsrun.vision.camera import PinholeCamera, point_interaction_matrix

# Fourth-order central differences: truncation O(h^4) and rounding O(eps/h) both stay near 1e-12 at this
# h, well below the 1e-6 relative tolerance (plain two-point differences at h = 1e-6 leave ~1e-8 of
# rounding on features built from cancelling moment sums, enough to fail a small row).
H = 1e-4
RTOL = 1e-6


# ---------------------------------------------------------------------------------------------------
# harness (imported by test_moments, test_features)


def hat(xi: np.ndarray) -> np.ndarray:
    v, w = xi[:3], xi[3:]
    T = np.zeros((4, 4))
    T[:3, :3] = [[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]
    T[:3, 3] = v
    return T


def moved(points_cam: np.ndarray, xi: np.ndarray, h: float) -> np.ndarray:
    """Static points seen from the camera after it moved by exp(h ξ^) in its own frame."""
    T = expm(h * hat(xi))
    R, t = T[:3, :3], T[:3, 3]
    return (points_cam - t) @ R  # rows: R^T (P − t)


def fd_interaction(f, points_cam: np.ndarray, h: float = H) -> np.ndarray:
    """Central-difference interaction matrix (n, 6) of f(points_cam) -> (n,) under a real camera motion
    (five-point stencil: f'(0) ≈ (f(−2h) − 8 f(−h) + 8 f(h) − f(2h)) / 12h)."""
    cols = []
    for c in range(6):
        xi = np.zeros(6)
        xi[c] = 1.0
        f1, f_1 = f(moved(points_cam, xi, h)), f(moved(points_cam, xi, -h))
        f2, f_2 = f(moved(points_cam, xi, 2 * h)), f(moved(points_cam, xi, -2 * h))
        cols.append((f_2 - 8.0 * f_1 + 8.0 * f1 - f2) / (12.0 * h))
    return np.column_stack(cols)


def assert_rows_close(L: np.ndarray, L_fd: np.ndarray, s: np.ndarray, rtol: float = RTOL) -> None:
    """Row-wise ‖L_i − L_fd,i‖ ≤ rtol ‖L_fd,i‖, plus a floor for the rounding of the difference
    quotient (ε |s_i| / h) so rows that are exactly zero compare too."""
    err = np.linalg.norm(L - L_fd, axis=1)
    tol = rtol * np.linalg.norm(L_fd, axis=1) + 1e-9 * (1.0 + np.abs(s))
    bad = np.flatnonzero(err > tol)
    assert bad.size == 0, f"rows {bad}: analytic {L[bad]} vs fd {L_fd[bad]}"


def project(points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return points_cam[:, :2] / points_cam[:, 2:3], points_cam[:, 2].copy()


def plane_of(points_cam: np.ndarray) -> np.ndarray:
    """(A, B, C) with 1/Z = A x + B y + C for coplanar camera-frame points (n·P = d ⇒ (A,B,C) = n/d),
    n fitted by SVD so no particular triple of points matters."""
    c = points_cam.mean(axis=0)
    n = np.linalg.svd(points_cam - c)[2][-1]
    return n / (n @ c)


@st.composite
def planar_frames(draw):
    """A plane in front of the camera, not parallel to the image (A, B ≠ 0): origin and 2-D basis."""
    sx = draw(st.sampled_from([-1.0, 1.0]))
    sy = draw(st.sampled_from([-1.0, 1.0]))
    nx = sx * draw(st.floats(0.1, 0.6))
    ny = sy * draw(st.floats(0.1, 0.6))
    n = np.array([nx, ny, -1.0])
    n /= np.linalg.norm(n)
    o = np.array([draw(st.floats(-0.05, 0.05)), draw(st.floats(-0.05, 0.05)), draw(st.floats(0.3, 1.0))])
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return o, e1, e2


def on_plane(frame, uv: np.ndarray) -> np.ndarray:
    o, e1, e2 = frame
    return o + uv[:, :1] * e1 + uv[:, 1:] * e2


@st.composite
def point_clouds(draw, min_n: int = 4, max_n: int = 7):
    """Random, generically non-symmetric coplanar 3-D points (N, 3) on a tilted plane."""
    n = draw(st.integers(min_n, max_n))
    frame = draw(planar_frames())
    uv = np.array([[draw(st.floats(-0.12, 0.12)), draw(st.floats(-0.12, 0.12))] for _ in range(n)])
    d = uv - uv.mean(axis=0)
    assume(np.linalg.det(d.T @ d) > 1e-5)  # well spread: not (nearly) collinear
    return on_plane(frame, uv)


@st.composite
def polygons(draw, convex: bool | None = None):
    """Random simple polygon (N, 3) on a tilted plane: convex (points on an ellipse) or star-shaped
    non-convex (random radii), vertices by increasing angle so edges never cross."""
    n = draw(st.integers(4, 8))
    convex = draw(st.booleans()) if convex is None else convex
    gaps = np.array([draw(st.floats(0.3, 1.0)) for _ in range(n)])
    ang = np.cumsum(gaps) / gaps.sum() * 2 * math.pi + draw(st.floats(0, 2 * math.pi))
    a, b = draw(st.floats(0.05, 0.12)), draw(st.floats(0.04, 0.1))
    r = np.ones(n) if convex else np.array([draw(st.floats(0.35, 1.0)) for _ in range(n)])
    uv = np.column_stack((a * r * np.cos(ang), b * r * np.sin(ang)))
    if draw(st.booleans()):
        uv = uv[::-1]  # either orientation
    return on_plane(draw(planar_frames()), uv)


# ---------------------------------------------------------------------------------------------------
# tests


def test_from_fovy_matches_mujoco_convention():
    cam = PinholeCamera.from_fovy(45.0, 640, 480)
    f = 240.0 / math.tan(math.radians(22.5))
    assert cam.fx == pytest.approx(f) and cam.fy == pytest.approx(f)
    assert (cam.cx, cam.cy, cam.width, cam.height) == (320.0, 240.0, 640, 480)
    # A point on the top edge of the vertical field of view lands on the image border.
    xy = np.array([[0.0, -math.tan(math.radians(22.5))]])
    assert cam.to_pixels(xy)[0] == pytest.approx([320.0, 0.0])
    with pytest.raises(FeatureError):
        PinholeCamera.from_fovy(0.0, 640, 480)


def test_project_and_pixel_round_trip():
    cam = PinholeCamera.from_fovy(60.0, 320, 240)
    P = np.array([[0.1, -0.05, 0.5], [-0.2, 0.1, 1.0], [0.0, 0.0, 2.0]])
    xy, Z = cam.project(P)
    assert np.allclose(xy, P[:, :2] / P[:, 2:])
    assert np.allclose(Z, P[:, 2])
    assert np.allclose(cam.to_normalized(cam.to_pixels(xy)), xy)
    with pytest.raises(FeatureError):
        cam.project(np.array([[0.0, 0.0, -1.0]]))
    with pytest.raises(FeatureError):
        cam.project(np.zeros((3, 2)))


def test_fov_margin_and_in_view():
    cam = PinholeCamera.from_fovy(60.0, 320, 240)
    centre = np.zeros((1, 2))
    assert cam.fov_margin_px(centre) == pytest.approx(120.0)
    outside = cam.to_normalized(np.array([[330.0, 100.0]]))
    assert cam.fov_margin_px(np.vstack((centre, outside))) == pytest.approx(-10.0)
    near_edge = cam.to_normalized(np.array([[5.0, 100.0]]))
    assert cam.in_view(near_edge) and not cam.in_view(near_edge, margin_px=6.0)
    assert not cam.in_view(outside)


@settings(max_examples=25, deadline=None)
@given(point_clouds())
def test_point_interaction_matrix_matches_moving_camera(P):
    xy, Z = project(P)
    L = point_interaction_matrix(xy, Z)
    L_fd = fd_interaction(lambda Q: project(Q)[0].ravel(), P)
    assert_rows_close(L, L_fd, xy.ravel())


def test_point_interaction_matrix_fills_out():
    xy = np.array([[0.1, 0.2], [-0.3, 0.05]])
    Z = np.array([0.5, 2.0])
    out = np.full((4, 6), np.nan)
    assert point_interaction_matrix(xy, Z, out=out) is out
    assert np.array_equal(out, point_interaction_matrix(xy, Z))
    x, y = xy[0]
    assert np.allclose(out[0], [-2.0, 0.0, x / 0.5, x * y, -(1 + x * x), y])
    assert np.allclose(out[1], [0.0, -2.0, y / 0.5, 1 + y * y, -x * y, -x])


# --- compiled kernels (vsrun.jit) against the numpy code of PinholeCamera


def _pose_and_points(rng, spread: float) -> tuple[np.ndarray, np.ndarray]:
    """A random camera pose (4, 4) and 5 world points about 1 m ahead of it, ``spread`` m apart."""
    R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3] = R * np.sign(np.linalg.det(R))
    T[:3, 3] = rng.normal(size=3)
    return T, (T[:3, 3] + (rng.normal(size=(5, 3)) * spread + [0.0, 0.0, 1.0]) @ T[:3, :3].T).copy()


def test_view_and_fov_margin_kernels_equal_numpy():
    from vsrun.vision import camera as cam_mod

    if jit.kernel_of(cam_mod._view) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    cam = PinholeCamera.from_fovy(60.0, 320, 240)
    rng = np.random.default_rng(3)
    for _ in range(50):
        T, P = _pose_and_points(rng, 0.1)
        xy, Z = cam.view(T, P)
        xy_ref, Z_ref = cam.project((P - T[:3, 3]) @ T[:3, :3])
        np.testing.assert_allclose(xy, xy_ref, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(Z, Z_ref, rtol=1e-12)
        margin_ref = min(cam.fx * xy[:, 0].min() + cam.cx, cam.width - (cam.fx * xy[:, 0].max() + cam.cx),
                         cam.fy * xy[:, 1].min() + cam.cy, cam.height - (cam.fy * xy[:, 1].max() + cam.cy))
        assert cam.fov_margin_px(xy) == pytest.approx(margin_ref, rel=1e-12, abs=1e-12)
    behind = np.array([[0.0, 0.0, -1.0], [0.1, 0.0, 1.0]])
    with pytest.raises(FeatureError, match="behind the camera"):
        cam.view(np.eye(4), behind)
    with pytest.raises(FeatureError, match="behind the camera"):
        cam.project(behind)


@pytest.mark.parametrize("compiled", [True, False], ids=["jit", "numpy"])
def test_view_into_is_view_and_fov_margin_in_the_callers_arrays(compiled):
    """The control loop's observation: the points and depths of view() written into reused arrays, and the FOV
    margin of those points; −∞ when a point is at or behind the camera. Kernel and numpy agree to 1e-12."""
    from contextlib import nullcontext

    from vsrun import jit

    cam = PinholeCamera.from_fovy(60.0, 320, 240)
    rng = np.random.default_rng(4)
    xy, Z = np.empty((5, 2)), np.empty(5)
    with nullcontext() if compiled else jit.disabled():
        for _ in range(30):
            T, P = _pose_and_points(rng, 0.3)
            margin, mean_depth = cam.view_into(T, P, xy, Z)
            with jit.disabled():
                xy_ref, Z_ref = cam.project((P - T[:3, 3]) @ T[:3, :3])
                margin_ref = cam.fov_margin_px(xy_ref)
            np.testing.assert_allclose(xy, xy_ref, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(Z, Z_ref, rtol=1e-12)
            assert margin == pytest.approx(margin_ref, rel=1e-12, abs=1e-12)
            assert margin == pytest.approx(cam.fov_margin_px(xy), rel=1e-12, abs=1e-12)
            assert mean_depth == Z.sum() / 5  # below 8 points numpy sums in order, as the kernel
        behind = np.array([[0.1, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.1, 1.0], [0.1, 0.1, 1.0], [0.0, 0.2, 0.0]])
        margin, mean_depth = cam.view_into(np.eye(4), behind, xy, Z)
        assert margin == -np.inf and np.isnan(mean_depth)
