"""Features (eqs. 11–19, s_x, s_y), feature sets (eq. 23), eq. (30), eqs. (12)–(17) identities."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from test_camera import assert_rows_close, fd_interaction, plane_of, point_clouds, polygons, project

from vsrun.errors import FeatureError
from vsrun.vision.features import (
    FEATURE_SET_NAMES,
    area,
    centroid,
    centroid_jacobian,
    evaluate,
    get_feature_set,
    invariants,
    object_moments,
    orientation,
    px_py,
    second_moments,
    sx_sy,
    variance_jacobian,
    variance_task,
)
from vsrun.vision.moments import point_moments

BLOCKS = (centroid, second_moments, area, orientation, invariants, px_py, sx_sy)

# Eq. (30) scene (docs/derivations.md): 0.16 m × 0.10 m rectangle, long side along x, parallel at Z = 0.2422 m.
Z30 = 0.2422
CORNERS30 = np.array([[0.08, 0.05], [-0.08, 0.05], [-0.08, -0.05], [0.08, -0.05]]) / Z30
L30 = np.array(
    [
        [-4.1288, 0, 0, 0, -1.1091, 0],
        [0, -4.1288, 0, 1.0426, 0, 0],
        [0, 0, 5.0114, 0, 0, 0],
        [0, 0, 0, -0.1839, 0, 0],
        [0, 0, 0, 0, 0.1839, 0],
        [0, 0, 0, 0, 0, -1],
    ]
)
L30_PAPER = np.array(
    [
        [-4.13, 0, 0, 0, -1.11, 0],
        [0, -4.13, 0, 1.04, 0, 0],
        [0, 0, 5.01, 0, 0, 0],
        [0, 0, 0, -0.18, 0, 0],
        [0, 0, 0, 0, 0.18, 0],
        [0, 0, 0, 0, 0, -1],
    ]
)


def _object(Q, dense: bool, on_plane: bool = False) -> dict:
    """evaluate() arguments for camera-frame points Q: dense polygon, points+depths or points+plane."""
    xy, Z = project(Q)
    if dense:
        return {"polygon": xy, "plane": plane_of(Q)}
    return {"points": xy, "plane": plane_of(Q)} if on_plane else {"points": xy, "depths": Z}


def _well_posed(Q, dense: bool) -> None:
    """Skip examples where s_x, s_y / α are (nearly) undefined: I1 ≈ 0."""
    try:
        mom = object_moments(**_object(Q, dense))
    except FeatureError:
        assume(False)
    (I1, _, I3), _ = invariants(mom)
    assume(I1 > 1e-3 * I3 * I3)


def _check_blocks(P, dense: bool) -> None:
    _well_posed(P, dense)
    for block in BLOCKS:
        s, L = block(object_moments(**_object(P, dense)))
        names = ("alpha",) * s.shape[0] if block is orientation else ()
        L_fd = _fd_near(lambda Q, b=block: b(object_moments(**_object(Q, dense)))[0], P, s, names)
        assert_rows_close(L, L_fd, s)


@settings(max_examples=30, deadline=None)
@given(point_clouds())
def test_every_feature_row_discrete(P):
    _check_blocks(P, dense=False)


@settings(max_examples=30, deadline=None)
@given(polygons())
def test_every_feature_row_dense(P):
    _check_blocks(P, dense=True)


def _near(values: np.ndarray, ref: np.ndarray, names) -> np.ndarray:
    """``values`` with the orientation α taken modulo π nearest to ``ref``: α = ½ atan2(2μ11, μ20 − μ02)
    jumps by π across the branch cut, which a difference quotient must not see as a rate."""
    out = values.copy()
    for i, n in enumerate(names):
        if n == "alpha":
            out[i] = ref[i] + (values[i] - ref[i] + 0.5 * np.pi) % np.pi - 0.5 * np.pi
    return out


def _fd_near(f, P, ref: np.ndarray, names) -> np.ndarray:
    """Finite-difference interaction matrix of ``f`` at ``P``, α rows taken nearest to ``ref``."""
    return fd_interaction(lambda Q: _near(f(Q), ref, names), P)


def _check_sets(P, names, dense: bool, on_plane: bool = False) -> None:
    for name in names:
        fv = evaluate(name, **_object(P, dense, on_plane))
        L_fd = _fd_near(lambda Q, n=name: evaluate(n, **_object(Q, dense, on_plane)).s, P, fv.s, fv.names)
        assert_rows_close(fv.L, L_fd, fv.s)
        L1_fd = _fd_near(lambda Q, n=name: evaluate(n, **_object(Q, dense, on_plane)).s1, P, fv.s1, fv.names1)
        assert_rows_close(fv.L1, L1_fd, fv.s1)


# α across its branch cut (2μ11 ≈ 0, μ20 < μ02): a wrapped difference quotient once read −2619 for −1.
ALPHA_BRANCH_CUT = np.array([[0.01494242, 0, 0.62985087], [0.03961333, 0.04619115, 0.64523409],
                             [-0.00704605, 0.10088352, 0.64166528], [0.00355069, -0.11547787, 0.60583027],
                             [0.08064733, 0, 0.64871537]])


# tc_region takes the points as the vertices of a polygon, in order: not any point cloud (test_features_tc.py)
POINT_SETS = tuple(n for n in FEATURE_SET_NAMES if n != "tc_region")


@settings(max_examples=30, deadline=None)
@given(point_clouds())
@example(ALPHA_BRANCH_CUT)
def test_every_set_discrete_with_depths(P):
    _well_posed(P, dense=False)
    _check_sets(P, POINT_SETS, dense=False)


@settings(max_examples=20, deadline=None)
@given(point_clouds())
def test_every_set_discrete_on_plane(P):
    _well_posed(P, dense=False)
    _check_sets(P, POINT_SETS, dense=False, on_plane=True)


@settings(max_examples=30, deadline=None)
@given(polygons())
def test_moment_sets_dense(P):
    _well_posed(P, dense=True)
    _check_sets(P, ("s", "s_prime"), dense=True)


def test_eq30_reproduced():
    fv = evaluate("s_prime", points=CORNERS30, depths=np.full(4, Z30))
    assert fv.names == ("x_m", "y_m", "a", "s_x", "s_y", "alpha")
    assert np.allclose(fv.s, [0, 0, 0.6069, 0, 0, 0], atol=1e-4)
    assert np.allclose(fv.L, L30, atol=1e-3)
    assert np.allclose(fv.L, L30_PAPER, atol=0.005 + 1e-9)  # the paper's two decimals
    assert fv.names1 == ("x_m", "y_m", "a") and np.array_equal(fv.L1, fv.L[:3])
    # The corner order does not matter for moments.
    again = evaluate("s_prime", points=CORNERS30[[2, 0, 3, 1]], depths=np.full(4, Z30))
    assert np.allclose(again.s, fv.s, atol=1e-12) and np.allclose(again.L, fv.L, atol=1e-12)


def test_eq30_plane_variant_agrees():
    """Discrete points on the parallel plane 1/Z = 1/Z30 give the same matrix as per-point depths."""
    fv = evaluate("s_prime", points=CORNERS30, plane=np.array([0.0, 0.0, 1.0 / Z30]))
    assert np.allclose(fv.L, L30, atol=1e-3)


def _numerical_jacobian(f, xy: np.ndarray, h: float = 1e-7) -> np.ndarray:
    flat = xy.ravel()
    cols = []
    for k in range(flat.size):
        e = np.zeros_like(flat)
        e[k] = h
        cols.append((f((flat + e).reshape(xy.shape)) - f((flat - e).reshape(xy.shape))) / (2 * h))
    return np.column_stack(cols)


def test_centroid_and_variance_jacobians_eqs_13_15():
    xy = np.array([[0.1, 0.2], [-0.3, 0.1], [0.2, -0.25], [0.05, 0.3], [-0.1, -0.1]])
    J_m = _numerical_jacobian(lambda p: p.mean(axis=0), xy)
    J_v = _numerical_jacobian(variance_task, xy)
    assert np.allclose(centroid_jacobian(5), J_m, atol=1e-8)
    assert np.allclose(variance_jacobian(xy), J_v, atol=1e-8)
    mu = point_moments(xy).mu
    assert np.allclose(variance_task(xy), np.array([mu[2, 0], mu[0, 2]]) / 5)  # eq. (14)


def test_points_set_kept_task_is_centroid_and_variance():
    xy = np.array([[0.1, 0.2], [-0.3, 0.1], [0.2, -0.25], [0.05, 0.3]])
    Z = np.array([0.5, 0.6, 0.7, 0.55])
    fv = evaluate("points", points=xy, depths=Z)
    assert fv.names == ("x_1", "y_1", "x_2", "y_2", "x_3", "y_3", "x_4", "y_4")
    assert fv.names1 == ("x_m", "y_m", "var_x", "var_y")
    assert np.array_equal(fv.s, xy.ravel())
    mom = point_moments(xy, Z)
    assert np.allclose(fv.s1[2:], [mom.mu[2, 0] / 4, mom.mu[0, 2] / 4])
    L_var = np.stack((mom.L_mu[2, 0], mom.L_mu[0, 2])) / 4
    assert np.allclose(fv.L1, np.vstack((centroid(mom)[1], L_var)))  # eq. (17) = moment chain rule


def test_feature_set_registry():
    assert FEATURE_SET_NAMES == ("s", "s_prime", "points", "tc", "tc_points", "tc_region", "tc_plus")
    s = get_feature_set("s")
    assert s.names() == ("x_m", "y_m", "mu02", "mu20", "p_x", "p_y")
    assert s.kept_names == ("x_m", "y_m", "mu02", "mu20") and s.variance_index == (2, 3)
    sp = get_feature_set("s_prime")
    assert sp.kept_names == ("x_m", "y_m", "a") and sp.variance_index == (2,)
    pts = get_feature_set("points")
    assert pts.names(3) == ("x_1", "y_1", "x_2", "y_2", "x_3", "y_3") and pts.variance_index == (2, 3)
    with pytest.raises(FeatureError, match=r"'nope'.*s, s_prime, points"):
        get_feature_set("nope")


def test_s_values_and_invariants_at_goal():
    """At the eq. (30) pose p_x = I1/I3² with I3 = μ20 + μ02 (0 would need I1 = 0; the printed
    I3 = μ20 − μ02 would give exactly 1)."""
    fv = evaluate("s", points=CORNERS30, depths=np.full(4, Z30))
    mu20, mu02 = 4 * CORNERS30[0, 0] ** 2, 4 * CORNERS30[0, 1] ** 2
    assert np.allclose(fv.s[:4], [0, 0, mu02, mu20])
    assert fv.s[4] == pytest.approx(((mu20 - mu02) / (mu20 + mu02)) ** 2)
    assert fv.s[5] == pytest.approx(0.0, abs=1e-12)


def test_alpha_row_is_minus_one_on_wz():
    fv = evaluate("s_prime", points=CORNERS30 @ [[0.9, 0.1], [-0.1, 0.9]], depths=np.full(4, Z30))
    assert fv.L[5, 5] == pytest.approx(-1.0)


SQUARE = np.array([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1]])
GOOD = CORNERS30 + [0.01, -0.02]


@pytest.mark.parametrize(
    ("name", "kwargs", "match"),
    [
        ("s", {"points": GOOD[:2], "depths": np.ones(2)}, "at least 3"),
        (
            "s",
            {"points": np.array([[0, 0], [0.1, 0.1], [0.2, 0.2], [0.3, 0.3]]), "depths": np.ones(4)},
            "collinear",
        ),
        ("points", {"points": np.array([[0, 0], [0.1, 0], [0.2, 0]]), "depths": np.ones(3)}, "collinear"),
        ("s_prime", {"points": SQUARE, "depths": np.ones(4)}, "I1"),
        ("s_prime", {"polygon": SQUARE, "plane": np.array([0.0, 0.0, 2.0])}, "I1"),
        (
            "s",
            {"polygon": np.array([[0, 0], [0.1, 0.1], [0.2, 0.2]]), "plane": np.array([0, 0, 1.0])},
            "zero area",
        ),
        ("s", {"points": GOOD, "depths": np.array([1.0, np.nan, 1, 1])}, "NaN"),
        ("s", {"points": np.array([[0, np.inf], [1, 0], [0, 1]]), "depths": np.ones(3)}, "NaN"),
        ("s", {"points": GOOD, "depths": np.array([1.0, 0.0, 1, 1])}, "positive"),
        ("s", {"points": GOOD, "depths": np.ones(3)}, "shape"),
        ("s", {"points": GOOD.ravel(), "depths": np.ones(8)}, "shape"),
        ("s", {"points": GOOD}, "exactly one of depths"),
        (
            "s",
            {"points": GOOD, "depths": np.ones(4), "plane": np.array([0, 0, 1.0])},
            "exactly one of depths",
        ),
        ("s", {"points": GOOD, "plane": np.array([0, 0, -1.0])}, "1/Z <= 0"),
        ("s", {"polygon": GOOD}, "needs its plane"),
        ("s", {"polygon": GOOD, "depths": np.ones(4)}, "not per-point depths"),
        ("s", {"polygon": GOOD, "points": GOOD, "plane": np.array([0, 0, 1.0])}, "exactly one of points"),
        ("points", {"polygon": GOOD, "plane": np.array([0, 0, 1.0])}, "discrete points"),
    ],
)
def test_degenerate_input_raises(name, kwargs, match):
    with pytest.raises(FeatureError, match=match):
        evaluate(name, **kwargs)
