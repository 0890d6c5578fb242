"""Moments (eqs. 5–8) and their interaction rows (eqs. 9–10, Chaumette 2004) against a moving camera."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_camera import assert_rows_close, fd_interaction, plane_of, point_clouds, polygons, project

from vsrun.errors import FeatureError
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.moments import (
    centred_moments,
    image_moments,
    point_moments,
    points_interaction,
    polygon_moments,
    raw_moments_image,
    raw_moments_points,
    raw_moments_polygon,
)

ORDER = 4
TRI = np.add.outer(np.arange(ORDER + 1), np.arange(ORDER + 1)) <= ORDER


def _flat(mom):
    """Raw then centred moments of order ≤ 4 as one feature vector, with their rows."""
    s = np.concatenate((mom.m[TRI], mom.mu[TRI]))
    L = np.concatenate((mom.L_m[TRI], mom.L_mu[TRI]))
    return s, L


@settings(max_examples=30, deadline=None)
@given(point_clouds())
def test_point_moment_rows_match_moving_camera(P):
    xy, Z = project(P)
    s, L = _flat(point_moments(xy, Z, order=ORDER))
    L_fd = fd_interaction(lambda Q: _flat(point_moments(*project(Q), order=ORDER))[0], P)
    assert_rows_close(L, L_fd, s)


@settings(max_examples=20, deadline=None)
@given(point_clouds())
def test_points_on_plane_use_plane_depths(P):
    xy, Z = project(P)
    on_plane = point_moments(xy, plane=plane_of(P), order=ORDER)
    assert np.allclose(on_plane.L_m, point_moments(xy, Z, order=ORDER).L_m, rtol=1e-9, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(polygons())
def test_polygon_moment_rows_match_moving_camera(P):
    """Chaumette 2004's closed form, convex and non-convex polygons on tilted planes."""

    def values(Q):
        return _flat(polygon_moments(project(Q)[0], plane_of(Q), order=ORDER))[0]

    s, L = _flat(polygon_moments(project(P)[0], plane_of(P), order=ORDER))
    assert_rows_close(L, fd_interaction(values, P), s)


def _green_quadrature(v: np.ndarray, order: int) -> np.ndarray:
    """Independent check: m_pq = ∮ x^(p+1) y^q / (p+1) dy, Gauss–Legendre per edge (exact for these
    polynomial integrands), orientation fixed by the sign of m00."""
    t, w = np.polynomial.legendre.leggauss(order + 3)
    t, w = 0.5 * (t + 1.0), 0.5 * w
    a, b = v, np.roll(v, -1, axis=0)
    x = a[:, :1] + t * (b[:, :1] - a[:, :1])
    y = a[:, 1:] + t * (b[:, 1:] - a[:, 1:])
    dy = (b[:, 1] - a[:, 1])[:, None]
    m = np.zeros((order + 1, order + 1))
    for p in range(order + 1):
        for q in range(order + 1 - p):
            m[p, q] = np.sum(w * x ** (p + 1) * y**q * dy) / (p + 1)
    return m * np.sign(m[0, 0])


@settings(max_examples=40, deadline=None)
@given(polygons())
def test_polygon_moments_match_green_quadrature(P):
    v = project(P)[0]
    assert np.allclose(raw_moments_polygon(v, ORDER), _green_quadrature(v, ORDER), rtol=1e-10, atol=1e-16)


def test_rectangle_moments_closed_form_and_orientation_independence():
    x0, x1, y0, y1 = -0.2, 0.3, -0.1, 0.25
    rect = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    exact = np.array(
        [
            [
                (x1 ** (i + 1) - x0 ** (i + 1)) / (i + 1) * (y1 ** (j + 1) - y0 ** (j + 1)) / (j + 1)
                for j in range(5)
            ]
            for i in range(5)
        ]
    )
    m = raw_moments_polygon(rect, ORDER)
    assert np.allclose(m, exact * TRI, rtol=1e-12, atol=1e-18)
    assert np.allclose(raw_moments_polygon(rect[::-1], ORDER), m)  # clockwise
    assert np.allclose(raw_moments_polygon(np.roll(rect, 1, axis=0), ORDER), m)  # other start vertex


def _rasterise(v: np.ndarray, cam: PinholeCamera) -> np.ndarray:
    """Binary image of a polygon: even-odd rule at pixel centres."""
    u = np.arange(cam.width) + 0.5
    r = np.arange(cam.height) + 0.5
    X, Y = np.meshgrid((u - cam.cx) / cam.fx, (r - cam.cy) / cam.fy)
    inside = np.zeros(X.shape, dtype=bool)
    for (xa, ya), (xb, yb) in zip(v, np.roll(v, -1, axis=0), strict=True):
        crosses = (ya > Y) != (yb > Y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = xa + (Y - ya) * (xb - xa) / (yb - ya)
        inside ^= crosses & (X < x_cross)
    return inside.astype(float)


def test_image_moments_converge_to_polygon_moments():
    """A non-convex polygon rasterised at growing resolution: the error of every moment shrinks."""
    v = np.array([[-0.30, -0.20], [0.35, -0.25], [0.05, 0.0], [0.30, 0.28], [-0.25, 0.22]])
    exact = raw_moments_polygon(v, 3)
    errors = []
    for res in (50, 100, 200, 400):
        cam = PinholeCamera.from_fovy(90.0, res, res)
        errors.append(np.abs(raw_moments_image(_rasterise(v, cam), cam, 3) - exact).max())
    assert all(e1 < 0.7 * e0 for e0, e1 in zip(errors, errors[1:], strict=False)), errors
    assert errors[-1] < 2e-3 * np.abs(exact).max()


def test_image_moments_intensity_and_rows():
    cam = PinholeCamera.from_fovy(90.0, 400, 400)
    v = np.array([[-0.3, -0.2], [0.35, -0.25], [0.3, 0.28], [-0.25, 0.22]])
    img = _rasterise(v, cam)
    # Grey levels weight the integral (eq. 5): half intensity, half moments.
    assert np.allclose(raw_moments_image(0.5 * img, cam, 3), 0.5 * raw_moments_image(img, cam, 3))
    plane = np.array([0.4, -0.3, 2.0])
    dense_img = image_moments(img, cam, plane, order=3)
    dense_poly = polygon_moments(v, plane, order=3)
    assert not dense_img.discrete
    assert np.allclose(dense_img.L_m, dense_poly.L_m, atol=1e-2 * np.abs(dense_poly.L_m).max())
    with pytest.raises(FeatureError, match="image shape"):
        raw_moments_image(np.zeros((10, 10)), cam)


def test_centred_moments_are_translation_invariant():
    xy = np.array([[0.1, 0.2], [-0.3, 0.1], [0.2, -0.25], [0.05, 0.3], [0.0, -0.1]])
    mu, L = centred_moments(raw_moments_points(xy, ORDER))
    assert L is None
    assert abs(mu[1, 0]) < 1e-15 and abs(mu[0, 1]) < 1e-15
    mu_shift, _ = centred_moments(raw_moments_points(xy + [0.4, -0.7], ORDER))
    assert np.allclose(mu_shift, mu, atol=1e-13)
    d = xy - xy.mean(axis=0)
    assert mu[2, 1] == pytest.approx(np.sum(d[:, 0] ** 2 * d[:, 1]))  # eq. (8)


def test_points_interaction_of_m00_is_zero_and_m10_sums_eq3():
    xy = np.array([[0.1, 0.2], [-0.3, 0.1], [0.2, -0.25]])
    Z = np.array([0.5, 0.7, 0.9])
    L = points_interaction(xy, Z, 2)
    assert np.allclose(L[0, 0], 0.0)
    assert np.allclose(L[1, 0], [-np.sum(1 / Z), 0, np.sum(xy[:, 0] / Z), *L[1, 0, 3:]])


@pytest.mark.parametrize(
    "call",
    [
        lambda: point_moments(np.zeros((3, 3))),
        lambda: point_moments(np.array([[0.0, np.nan], [1, 1], [2, 0]])),
        lambda: point_moments(np.ones((3, 2)), depths=np.array([1.0, -1.0, 1.0])),
        lambda: point_moments(np.ones((3, 2)), depths=np.ones(2)),
        lambda: point_moments(np.ones((3, 2)), depths=np.ones(3), plane=np.array([0.0, 0.0, 1.0])),
        lambda: point_moments(np.ones((3, 2)), plane=np.array([0.0, 0.0, -1.0])),
        lambda: polygon_moments(np.ones((2, 2))),
        lambda: polygon_moments(np.eye(3, 2), plane=np.array([1.0, np.inf, 1.0])),
    ],
)
def test_bad_input_raises_feature_error(call):
    with pytest.raises(FeatureError):
        call()


@given(st.integers(1, 6))
def test_any_order(order):
    v = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0], [0.0, 1.0]])
    mom = polygon_moments(v, np.array([0.1, 0.2, 1.0]), order=order)
    assert mom.m.shape == (order + 1, order + 1) and mom.L_mu.shape == (order + 1, order + 1, 6)
    assert mom.m[0, 0] == pytest.approx(1.5)
