"""The discrete-point fast path of the moment feature sets (issue 7) equals the general path through
Moments and the feature blocks: values, rows, kept partition and errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from test_camera import plane_of, point_clouds, project

from vsrun.errors import FeatureError
from vsrun.vision.camera import point_interaction_matrix
from vsrun.vision.features import _point_rows, get_feature_set

MOMENT_SETS = ("s", "s_prime")


def _same(a, b) -> None:
    assert a.names == b.names and a.names1 == b.names1
    scale = max(1.0, float(np.abs(b.L).max()))
    np.testing.assert_allclose(a.s, b.s, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.L, b.L, rtol=1e-9, atol=1e-12 * scale)
    np.testing.assert_allclose(a.s1, b.s1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.L1, b.L1, rtol=1e-9, atol=1e-12 * scale)


def _both(fs, **kwargs):
    """(fast, general) results, or the two FeatureError messages."""
    out = []
    for f in (fs.evaluate, fs.evaluate_general):
        try:
            out.append(f(**kwargs))
        except FeatureError as e:
            out.append(str(e))
    return out


@settings(max_examples=60, deadline=None)
@given(point_clouds(min_n=3, max_n=9))
@pytest.mark.parametrize("name", MOMENT_SETS)
@pytest.mark.parametrize("on_plane", [False, True])
def test_fast_path_equals_general_path(name, on_plane, P):
    xy, Z = project(P)
    kwargs = {"points": xy, "plane": plane_of(P)} if on_plane else {"points": xy, "depths": Z}
    fast, general = _both(get_feature_set(name), **kwargs)
    if isinstance(general, str) or isinstance(fast, str):
        assert fast == general  # the same error, e.g. I1 ~ 0 for s_prime
    else:
        _same(fast, general)


@pytest.mark.parametrize("name", MOMENT_SETS)
def test_fast_path_at_the_desired_pose_and_on_degenerate_input(name):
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


@settings(max_examples=30, deadline=None)
@given(point_clouds(min_n=3, max_n=9))
def test_point_rows_equal_eq3(P):
    xy, Z = project(P)
    # x · (1/Z) against x / Z: equal to the last bit or so
    np.testing.assert_allclose(_point_rows(xy, Z), point_interaction_matrix(xy, Z).reshape(len(xy), 12),
                               rtol=1e-14, atol=1e-15)
