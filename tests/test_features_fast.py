"""The compiled moment feature sets of discrete points (vsrun.jit) equal the general path through Moments and
the feature blocks, their numpy reference: values, rows, kept partition and errors; likewise set ``points``."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from test_camera import plane_of, point_clouds, project

from vsrun import jit
from vsrun.errors import FeatureError
from vsrun.vision.features import get_feature_set

MOMENT_SETS = ("s", "s_prime")


def _same(a, b) -> None:
    assert a.names == b.names and a.names1 == b.names1
    scale = max(1.0, float(np.abs(b.L).max()))
    np.testing.assert_allclose(a.s, b.s, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.L, b.L, rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose(a.s1, b.s1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.L1, b.L1, rtol=1e-9, atol=1e-12 * scale)


def _both(fs, **kwargs):
    """(evaluate, general) results, or the two FeatureError messages."""
    return _results_or_errors(lambda: fs.evaluate(**kwargs), lambda: fs.evaluate_general(**kwargs))


def _results_or_errors(*calls):
    out = []
    for f in calls:
        try:
            out.append(f())
        except FeatureError as e:
            out.append(str(e))
    return out


@settings(max_examples=60, deadline=None)
@given(point_clouds(min_n=3, max_n=9))
@pytest.mark.parametrize("name", MOMENT_SETS)
@pytest.mark.parametrize("on_plane", [False, True])
def test_evaluate_equals_general_path(name, on_plane, P):
    xy, Z = project(P)
    kwargs = {"points": xy, "plane": plane_of(P)} if on_plane else {"points": xy, "depths": Z}
    fast, general = _both(get_feature_set(name), **kwargs)
    if isinstance(general, str) or isinstance(fast, str):
        assert fast == general  # the same error, e.g. I1 ~ 0 for s_prime
    else:
        _same(fast, general)


@pytest.mark.parametrize("name", MOMENT_SETS)
def test_evaluate_at_the_desired_pose_and_on_degenerate_input(name):
    corners = np.array([[0.08, 0.05], [-0.08, 0.05], [-0.08, -0.05], [0.08, -0.05]]) / 0.2422
    fast, general = _both(get_feature_set(name), points=corners, depths=np.full(4, 0.2422))
    _same(fast, general)
    for kwargs in ({"points": np.array([[0, 0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]), "depths": np.ones(4)},
                   {"points": np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]]), "depths": np.ones(4)},
                   {"points": corners, "depths": np.array([1.0, -1.0, 1.0, 1.0])},
                   {"points": corners[:2], "depths": np.ones(2)}):
        fast, general = _both(get_feature_set(name), **kwargs)
        if isinstance(general, str):
            assert fast == general
        else:
            _same(fast, general)


# --- the compiled kernel (vsrun.jit) against the general path: 1e-9 relative (its raw moments lose a few
# digits to cancellation), the same errors

def _kernel_or_skip():
    from vsrun.vision import features

    if jit.kernel_of(features._moment_features) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    return features._moment_features.kernel


def _kernel_vs_numpy(name, xy, Z):
    """(kernel, numpy) values and rows, or their two FeatureError messages."""
    kernel = _kernel_or_skip()
    fs = get_feature_set(name)

    def numpy_path():
        v = fs.evaluate_general(points=xy, depths=Z)
        return v.s, v.L

    def compiled():
        s, L = np.empty(6), np.empty((6, 6))
        kernel(xy, Z, fs._kernel, s, L)
        return s, L

    return _results_or_errors(compiled, numpy_path)


@settings(max_examples=80, deadline=None)
@given(point_clouds(min_n=3, max_n=9))
@pytest.mark.parametrize("name", MOMENT_SETS)
def test_kernel_equals_the_general_path(name, P):
    xy, Z = project(P)
    compiled, reference = _kernel_vs_numpy(name, np.ascontiguousarray(xy), np.ascontiguousarray(Z))
    if isinstance(reference, str) or isinstance(compiled, str):
        assert compiled == reference
        return
    for a, b in zip(compiled, reference, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12 * max(1.0, float(np.abs(b).max())))


@pytest.mark.parametrize("name", MOMENT_SETS)
def test_kernel_raises_the_numpy_errors(name):
    corners = np.array([[0.08, 0.05], [-0.08, 0.05], [-0.08, -0.04], [0.08, -0.05]])
    cases = [
        (np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]), np.ones(4)),  # collinear
        (np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]]), np.ones(4)),  # square: I1 = 0
        (corners, np.array([1.0, -1.0, 1.0, 1.0])),
        (corners, np.array([1.0, np.nan, 1.0, 1.0])),
        (np.where(np.eye(4, 2, dtype=bool), np.inf, corners), np.ones(4)),
    ]
    for xy, Z in cases:
        compiled, reference = _kernel_vs_numpy(name, xy, Z)
        if isinstance(reference, str):
            assert compiled == reference
        else:
            np.testing.assert_allclose(compiled[1], reference[1], rtol=1e-9, atol=1e-12)


def test_evaluate_dispatches_to_the_kernel_only_for_plain_arrays():
    """Lists, non-contiguous views and plane depths take the numpy path: same numbers either way."""
    corners = np.array([[0.08, 0.05], [-0.07, 0.05], [-0.08, -0.04], [0.08, -0.05]]) / 0.25
    Z = np.array([0.24, 0.25, 0.26, 0.24])
    fs = get_feature_set("s_prime")
    direct = fs.evaluate(points=corners, depths=Z)
    wide = np.zeros((4, 4))
    wide[:, ::2] = corners
    for points, depths in ((corners.tolist(), Z.tolist()), (wide[:, ::2], Z)):
        other = fs.evaluate(points=points, depths=depths)
        np.testing.assert_allclose(other.L, direct.L, rtol=1e-12, atol=1e-14)


def _point_kernel_vs_numpy(xy, Z):
    """(kernel, numpy) (s, L, s1, L1) of set ``points``, or their two FeatureError messages."""
    from vsrun.vision import features

    if jit.kernel_of(features._point_features) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    fs = get_feature_set("points")

    def compiled():
        out = fs.allocate(xy.shape[0])
        features._point_features.kernel(xy, Z, out.s, out.L, out.s1, out.L1)
        return out.s, out.L, out.s1, out.L1

    def numpy_path():
        v = fs._evaluate_numpy(xy, Z, None)
        return v.s, v.L, v.s1, v.L1

    return _results_or_errors(compiled, numpy_path)


@settings(max_examples=80, deadline=None)
@given(point_clouds(min_n=3, max_n=9))
def test_point_kernel_equals_numpy(P):
    xy, Z = project(P)
    compiled, reference = _point_kernel_vs_numpy(np.ascontiguousarray(xy), np.ascontiguousarray(Z))
    if isinstance(reference, str) or isinstance(compiled, str):
        assert compiled == reference
        return
    for a, b in zip(compiled, reference, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * float(np.abs(b).max()))


def test_point_kernel_raises_the_numpy_errors():
    corners = np.array([[0.08, 0.05], [-0.08, 0.05], [-0.08, -0.04], [0.08, -0.05]])
    for xy, Z in ((np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]), np.ones(4)),  # collinear
                  (np.array([[0.1, 0.1], [0.1, 0.1], [0.1, 0.1]]), np.ones(3)),  # coincident
                  (corners, np.array([1.0, -1.0, 1.0, 1.0])),
                  (corners, np.array([1.0, np.nan, 1.0, 1.0])),
                  (np.where(np.eye(4, 2, dtype=bool), np.inf, corners), np.ones(4))):
        compiled, reference = _point_kernel_vs_numpy(xy, Z)
        assert isinstance(reference, str) and compiled == reference


@pytest.mark.parametrize("name", ["s", "s_prime", "points"])
@pytest.mark.parametrize("compiled", [True, False], ids=["jit", "numpy"])
def test_evaluate_into_fills_the_buffers_with_evaluate(name, compiled):
    """The control loop's call: the values of evaluate, written into one set of arrays reused step after step
    (s1, L1 stay views of s, L for the moment sets); the same errors."""
    from contextlib import nullcontext

    from vsrun import jit

    fs = get_feature_set(name)
    out = fs.allocate(4)
    arrays = (out.s, out.L, out.s1, out.L1)
    rng = np.random.default_rng(5)
    corners = np.array([[0.08, 0.05], [-0.07, 0.05], [-0.08, -0.04], [0.08, -0.05]]) / 0.25
    with nullcontext() if compiled else jit.disabled():
        for _ in range(5):
            xy = corners + rng.normal(scale=0.02, size=(4, 2))
            Z = 0.25 + rng.normal(scale=0.01, size=4)
            assert fs.evaluate_into(xy, Z, out) is out
            assert all(a is b for a, b in zip((out.s, out.L, out.s1, out.L1), arrays, strict=True))
            _same(out, fs.evaluate(points=xy, depths=Z))
        if name != "points":
            assert out.s1.base is out.s and out.L1.base is out.L
        with pytest.raises(FeatureError, match="collinear"):
            fs.evaluate_into(np.array([[0.0, 0.0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]), np.ones(4), out)
        with pytest.raises(FeatureError, match="strictly positive"):
            fs.evaluate_into(corners, np.array([1.0, -1.0, 1.0, 1.0]), out)
    with pytest.raises(FeatureError, match="at least 3"):
        fs.allocate(2)
