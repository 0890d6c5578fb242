"""L̂ of eq. (29): modes desired / current / mean and the depth used in L(t)."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.errors import ConfigError, FeatureError
from vsrun.vision.estimator import DEPTH_SOURCES, ESTIMATOR_MODES, InteractionEstimator
from vsrun.vision.features import FEATURE_SET_NAMES, get_feature_set

Z_DES = 0.2422
CORNERS = np.array([[0.08, 0.05], [-0.08, 0.05], [-0.08, -0.05], [0.08, -0.05]])
POINTS = CORNERS / 0.4 @ np.array([[0.95, 0.3], [-0.3, 0.95]]) + [0.05, -0.03]  # tilted, off-centre
DEPTHS = np.array([0.38, 0.41, 0.43, 0.40])
PLANE = np.array([0.1, -0.2, 2.5])


def _setup(name: str, mode: str, depth: str):
    fs = get_feature_set(name)
    desired = fs.evaluate(points=CORNERS / Z_DES, depths=np.full(4, Z_DES))
    current = fs.evaluate(points=POINTS, depths=DEPTHS)
    return fs, desired, current, InteractionEstimator(fs, mode, depth, desired, Z_DES)


@pytest.mark.parametrize("name", FEATURE_SET_NAMES)
def test_modes(name):
    fs, desired, current, est = _setup(name, "desired", "true")
    L, L1 = est.estimate(current, POINTS, DEPTHS)
    assert np.array_equal(L, desired.L) and np.array_equal(L1, desired.L1)

    _, _, _, est = _setup(name, "current", "true")
    L, L1 = est.estimate(current, POINTS, DEPTHS)
    assert np.array_equal(L, current.L) and np.array_equal(L1, current.L1)

    _, _, _, est = _setup(name, "mean", "true")
    L, L1 = est.estimate(current, POINTS, DEPTHS)
    assert np.allclose(L, 0.5 * (desired.L + current.L)) and np.allclose(L1, 0.5 * (desired.L1 + current.L1))


@pytest.mark.parametrize("name", FEATURE_SET_NAMES)
def test_depth_sources(name):
    fs, _, current, est = _setup(name, "current", "desired")
    at_z_des = fs.evaluate(points=POINTS, depths=np.full(4, Z_DES))
    L, L1 = est.estimate(current, POINTS, DEPTHS)
    assert np.allclose(L, at_z_des.L) and np.allclose(L1, at_z_des.L1)
    assert not np.allclose(L, current.L)  # the true depths differ from z_des

    fs, _, current, est = _setup(name, "current", "plane")
    on_plane = fs.evaluate(points=POINTS, plane=PLANE)
    L, L1 = est.estimate(current, POINTS, DEPTHS, plane=PLANE)
    assert np.allclose(L, on_plane.L) and np.allclose(L1, on_plane.L1)
    with pytest.raises(ConfigError, match="plane"):
        est.estimate(current, POINTS, DEPTHS)


def test_bad_configuration_names_the_value_and_the_choices():
    fs = get_feature_set("s_prime")
    desired = fs.evaluate(points=CORNERS / Z_DES, depths=np.full(4, Z_DES))
    with pytest.raises(ConfigError, match=r"'average'.*desired, current, mean"):
        InteractionEstimator(fs, "average", "true", desired, Z_DES)
    with pytest.raises(ConfigError, match=r"'guess'.*true, desired, plane"):
        InteractionEstimator(fs, "mean", "guess", desired, Z_DES)
    with pytest.raises(ConfigError, match="z_des"):
        InteractionEstimator(fs, "mean", "true", desired, -1.0)
    assert ESTIMATOR_MODES == ("desired", "current", "mean") and DEPTH_SOURCES == ("true", "desired", "plane")


@pytest.mark.parametrize("name", FEATURE_SET_NAMES)
@pytest.mark.parametrize("depth", ["true", "desired"])
def test_mean_reuses_its_arrays_and_follows_the_current_features(name, depth):
    """The estimator writes L̂ (and L̂1) into the same arrays every step, the bits of ½ (L_des + L(t))."""
    fs, desired, _, est = _setup(name, "mean", depth)
    first = None
    for shift in (0.0, 0.01, -0.02):
        points = POINTS + shift
        current = fs.evaluate(points=points, depths=DEPTHS)
        L, L1 = est.estimate(current, points, DEPTHS)
        now = current if depth == "true" else fs.evaluate(points=points, depths=np.full(4, Z_DES))
        assert np.array_equal(L, 0.5 * (desired.L + now.L)) and np.array_equal(L1, 0.5 * (desired.L1 + now.L1))
        if first is None:
            first = L, L1
        assert L is first[0] and L1 is first[1]


@pytest.mark.parametrize("name", FEATURE_SET_NAMES)
def test_plane_depths_reuse_the_arrays_of_the_plane_evaluation(name):
    fs, _, current, est = _setup(name, "current", "plane")
    L, L1 = est.estimate(current, POINTS, DEPTHS, plane=PLANE)
    on_plane = fs.evaluate(points=POINTS, plane=PLANE)
    np.testing.assert_allclose(L, on_plane.L, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(L1, on_plane.L1, rtol=1e-12, atol=1e-12)
    L_next, _ = est.estimate(current, POINTS + 0.01, DEPTHS, plane=PLANE)
    assert L_next is L
    with pytest.raises(FeatureError, match="1/Z <= 0"):
        est.estimate(current, POINTS, DEPTHS, plane=np.array([0.0, 0.0, -1.0]))


def test_mean_kernel_equals_numpy():
    from vsrun import jit
    from vsrun.vision import estimator

    if jit.kernel_of(estimator._mean) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(2)
    for shape in ((6, 6), (8, 6), (4, 6)):
        a, b = rng.normal(size=shape) * 10.0 ** rng.integers(-6, 6, size=shape), rng.normal(size=shape)
        compiled, reference = np.empty(shape), np.empty(shape)
        estimator._mean(a, b, compiled)
        with jit.disabled():
            estimator._mean(a, b, reference)
        np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=0.0)
        assert np.array_equal(compiled, reference)  # the same two roundings


def _random_pose(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    T = np.eye(4)
    T[:3, :3] = q * np.sign(np.linalg.det(q))  # a rotation
    T[:3, 3] = rng.normal(size=3)
    return T


def test_target_plane_gives_the_depths_of_the_corners():
    """1/Z = A x + B y + C at the corners' own image points (the plane of depth source "plane")."""
    from vsrun.vision.estimator import target_plane

    rng = np.random.default_rng(5)
    for _ in range(20):
        T = _random_pose(rng)
        corners = rng.normal(size=(4, 3))
        corners[3] = corners[0] + (corners[1] - corners[0]) + 0.5 * (corners[2] - corners[0])  # coplanar
        cam = (corners - T[:3, 3]) @ T[:3, :3]
        xy, Z = cam[:, :2] / cam[:, 2:], cam[:, 2]
        A, B, C = target_plane(T, corners)
        np.testing.assert_allclose(1.0 / (A * xy[:, 0] + B * xy[:, 1] + C), Z, rtol=1e-9)


def test_target_plane_kernel_equals_numpy():
    from vsrun import jit
    from vsrun.vision import estimator

    if jit.kernel_of(estimator._target_plane) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(6)
    for _ in range(50):
        T, corners = _random_pose(rng), rng.normal(size=(4, 3)) * 10.0 ** rng.integers(-2, 2)
        compiled = estimator.target_plane(T, corners)
        with jit.disabled():
            reference = estimator.target_plane(T, corners)
        np.testing.assert_allclose(compiled, reference, rtol=1e-12, atol=0.0)
    out = np.empty(3)
    assert estimator.target_plane(T, corners, out) is out
    T_f, strided = np.asfortranarray(T), np.repeat(corners, 2, axis=0)[::2]  # other layouts: the reference
    np.testing.assert_allclose(estimator.target_plane(T_f, strided), reference, rtol=1e-12)
    assert not estimator._target_plane.kernel(T[:2], corners, out)  # shapes it does not read: numpy's errors


def test_plane_depths_kernel_equals_numpy_and_refuses_what_numpy_rejects():
    from vsrun import jit
    from vsrun.vision import estimator

    if jit.kernel_of(estimator._plane_depths) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    for name in FEATURE_SET_NAMES:
        fs, _, current, est = _setup(name, "mean", "plane")
        compiled = [a.copy() for a in est.estimate(current, POINTS, DEPTHS, plane=PLANE)]
        with jit.disabled():
            reference = est.estimate(current, POINTS, DEPTHS, plane=PLANE)
        for c, r in zip(compiled, reference, strict=True):
            np.testing.assert_allclose(c, r, rtol=1e-12, atol=1e-15)
        strided = np.asfortranarray(POINTS)  # the numpy path takes other layouts
        np.testing.assert_allclose(est.estimate(current, strided, DEPTHS, plane=PLANE)[0], reference[0], rtol=1e-12)
    for plane, message in (([0.1, np.nan, 2.5], "NaN or inf"), ([0.0, 0.0, -1.0], "1/Z <= 0")):
        with pytest.raises(FeatureError, match=message):
            est.estimate(current, POINTS, DEPTHS, plane=np.array(plane))
    Z = np.empty(4)
    assert not estimator._plane_depths.kernel(POINTS, np.array([0.0, 0.0, np.inf]), Z)
    assert not estimator._plane_depths.kernel(POINTS[:2], PLANE, Z[:2])  # fewer than 3 points
    with pytest.raises(FeatureError, match="at least 3"):
        est.estimate(current, POINTS[:2], DEPTHS[:2], plane=PLANE)
