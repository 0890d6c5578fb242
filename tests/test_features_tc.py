"""Feature set ``tc`` (Tahri & Chaumette 2005): analytic rows against a moving pinhole camera, α over (−π, π],
the normalisation by the reference view, and symmetric objects."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from test_camera import assert_rows_close, fd_interaction, plane_of, project

from vsrun.vision.features import evaluate, get_feature_set
from vsrun.vision.features_tc import CANONICAL, TahriChaumetteSet, plane_through

Z_DES = 0.2422
QUAD = np.array([[-0.08, -0.05], [0.075, -0.035], [0.05, 0.06], [-0.055, 0.04]])  # conf/target/quad.yaml
RECT = np.array([[-0.08, -0.05], [0.08, -0.05], [0.08, 0.05], [-0.08, 0.05]])


def camera_points(corners: np.ndarray, rotvec, t) -> np.ndarray:
    """Camera-frame points of the planar object (z = 0 of its frame) seen by a camera whose pose in the desired
    camera frame (parallel, at Z_DES over the object's origin) is (rotvec, t)."""
    P = np.column_stack([corners, np.full(len(corners), Z_DES)])  # in the desired camera frame
    R = Rotation.from_rotvec(rotvec).as_matrix()
    return (P - np.asarray(t)) @ R  # R^T (P − t)


def desired_set(corners=QUAD, kind="points") -> TahriChaumetteSet:
    return get_feature_set("tc").referenced(**_args(camera_points(corners, [0, 0, 0], [0, 0, 0]), kind))


def _args(Q: np.ndarray, kind: str) -> dict:
    xy, Z = project(Q)
    if kind == "points":
        return {"points": xy, "depths": Z}
    if kind == "on_plane":
        return {"points": xy, "plane": plane_of(Q)}
    return {"polygon": xy, "plane": plane_of(Q)}


def _wrapped(values: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """α taken modulo 2π nearest to ``ref``: its one jump is half a turn from the reference."""
    out = values.copy()
    out[5] = ref[5] + math.remainder(values[5] - ref[5], 2.0 * math.pi)
    return out


poses = st.tuples(
    st.lists(st.floats(-0.6, 0.6), min_size=3, max_size=3).map(np.array),  # tilt and turn, rad
    st.floats(-math.pi, math.pi),  # extra turn about the optical axis
    st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3).map(np.array),  # offset, m
)


@settings(max_examples=40, deadline=None)
@given(poses, st.sampled_from(["points", "on_plane", "polygon"]))
def test_rows_against_a_moving_camera(pose, kind):
    """L of every feature equals the central difference of s under a real camera motion (eq. 2), for points
    with depths, points on their plane and the dense polygon, at tilted, offset and turned views."""
    w, turn, t = pose
    rotvec = (Rotation.from_rotvec([0, 0, turn]) * Rotation.from_rotvec(w)).as_rotvec()
    fs = desired_set(kind=kind)
    Q = camera_points(QUAD, rotvec, t)
    fv = fs.evaluate(**_args(Q, kind))
    L_fd = fd_interaction(lambda P: _wrapped(fs.evaluate(**_args(P, kind)).s, fv.s), Q)
    assert_rows_close(fv.L, L_fd, fv.s)
    assert np.array_equal(fv.L1, fv.L[:3]) and fv.names1 == ("x_n", "y_n", "a_n")


@pytest.mark.parametrize("deg", [-179.0, -120.0, -30.0, 0.0, 45.0, 90.0, 150.0, 179.0, 180.0])
def test_alpha_follows_a_turn_about_the_optical_axis_over_the_whole_circle(deg):
    """A camera turned by θ about its optical axis sees α − α* = −θ over (−π, π] (the second-order angle alone
    would give it modulo π): the 180° turn of Chaumette's conundrum is a feature error of π, not 0."""
    fs = desired_set()
    fv = fs.evaluate(**_args(camera_points(QUAD, [0, 0, math.radians(deg)], [0, 0, 0]), "points"))
    turn = fv.s[5] - fs.reference.alpha
    assert abs(math.remainder(turn + math.radians(deg), 2 * math.pi)) < 1e-12
    assert abs(turn) <= math.pi + 1e-12  # at exactly 180° either end of the jump, by rounding
    assert fv.s[2] == pytest.approx(Z_DES, rel=1e-12)  # a turn about the axis keeps the area
    assert np.allclose(fv.s[3:5], fs.evaluate(**_args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), "points")).s[3:5])


def test_normalised_by_the_reference_view():
    """a_n = Z* √(a*/a): Z* at the desired view, the true depth of any parallel view, and x_n, y_n, a_n move with
    v_x, v_y, v_z alone at rate −1 there (Tahri & Chaumette 2005's decoupling)."""
    fs = desired_set()
    for dz in (0.0, 0.05, -0.1):
        Q = camera_points(QUAD, [0, 0, 0], [0.01, -0.02, dz])
        fv = fs.evaluate(**_args(Q, "points"))
        assert fv.s[2] == pytest.approx(Z_DES - dz, rel=1e-12)
        xy, _ = project(Q)
        assert np.allclose(fv.s[:2], fv.s[2] * xy.mean(axis=0), rtol=1e-12)
        assert np.allclose(fv.L[:3, :3], -np.eye(3), atol=1e-12)


def test_unbound_set_uses_the_canonical_reference():
    xy, Z = project(camera_points(QUAD, [0.1, -0.2, 0.3], [0.01, 0.0, 0.02]))
    fv = evaluate("tc", points=xy, depths=Z)
    d = xy - xy.mean(axis=0)
    assert get_feature_set("tc").reference == CANONICAL
    assert fv.s[2] == pytest.approx(1.0 / math.sqrt((d * d).sum()), rel=1e-12)
    z = d[:, 0] + 1j * d[:, 1]
    c21 = np.sum(np.abs(z) ** 2 * z)
    assert (c21 * np.exp(-1j * fv.s[5])).real > 0.0  # the half turn that points c21 along +x


def test_symmetric_object_keeps_alpha_modulo_pi():
    """The rectangle's third-order moments vanish: its reference says so, and a half turn is not seen."""
    fs = desired_set(RECT)
    assert fs.reference.symmetric and not desired_set(QUAD).reference.symmetric
    at_goal = fs.evaluate(**_args(camera_points(RECT, [0, 0, 0], [0, 0, 0]), "points")).s
    turned = fs.evaluate(**_args(camera_points(RECT, [0, 0, math.pi], [0, 0, 0]), "points")).s
    assert np.allclose(turned, at_goal, atol=1e-12)
    plus = get_feature_set("tc_plus").referenced(**_args(camera_points(RECT, [0, 0, 0], [0, 0, 0]), "points"))
    fv = plus.evaluate(**_args(camera_points(RECT, [0.2, 0.1, 0.3], [0.01, 0, 0]), "points"))
    assert plus.beta_ref == 0.0 and fv.s[6] == 0.0 and not fv.L[6].any() and np.isfinite(fv.L).all()


@settings(max_examples=15, deadline=None)
@given(poses, st.sampled_from(["points", "on_plane"]))
def test_tc_points_rows_against_a_moving_camera(pose, kind):
    """``tc_points`` stacks tc over the points of eq. (3): every row against the moving camera too."""
    w, turn, t = pose
    rotvec = (Rotation.from_rotvec([0, 0, turn]) * Rotation.from_rotvec(w)).as_rotvec()
    fs = get_feature_set("tc_points").referenced(**_args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), "points"))
    Q = camera_points(QUAD, rotvec, t)
    fv = fs.evaluate(**_args(Q, kind))
    assert fv.s.shape == (14,) and fv.names[6:8] == ("x_1", "y_1")
    assert np.array_equal(fv.s[6:], project(Q)[0].ravel())
    L_fd = fd_interaction(lambda P: _wrapped(fs.evaluate(**_args(P, kind)).s, fv.s), Q)
    assert_rows_close(fv.L, L_fd, fv.s)
    if kind == "points":  # the loop's call: into preallocated arrays
        out = fs.allocate(4)
        assert fs.evaluate_into(*project(Q), out) is out and np.array_equal(out.L, fv.L)


@settings(max_examples=15, deadline=None)
@given(poses, st.sampled_from(["points", "on_plane"]))
def test_tc_region_rows_against_a_moving_camera(pose, kind):
    """``tc_region`` is tc of the region the corners bound: the exact polygon moments with a = m00, every row
    against the moving camera, from the corners with their depths (the plane fitted through them) or on the
    plane; and the same values as tc of the polygon itself."""
    w, turn, t = pose
    rotvec = (Rotation.from_rotvec([0, 0, turn]) * Rotation.from_rotvec(w)).as_rotvec()
    fs = get_feature_set("tc_region").referenced(**_args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), "points"))
    Q = camera_points(QUAD, rotvec, t)
    fv = fs.evaluate(**_args(Q, kind))
    L_fd = fd_interaction(lambda P: _wrapped(fs.evaluate(**_args(P, kind)).s, fv.s), Q)
    assert_rows_close(fv.L, L_fd, fv.s)
    dense = desired_set(kind="polygon").evaluate(**_args(Q, "polygon"))
    assert np.allclose(fv.s, dense.s, rtol=1e-10) and np.allclose(fv.L, dense.L, rtol=1e-9, atol=1e-12)


def test_tc_region_differs_from_tc_of_the_points():
    """The region's moments are not the corners': a_n is normalised by the area m00, and at a tilted view the
    region's (P_x, P_y) differ from the points' (the sets are different functions of the pose)."""
    region = get_feature_set("tc_region").referenced(**_args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), "points"))
    (p, q) = QUAD[2] - QUAD[0], QUAD[3] - QUAD[1]  # the diagonals: area = |p × q| / 2
    assert region.reference.a == pytest.approx(abs(p[0] * q[1] - p[1] * q[0]) / 2 / Z_DES**2)
    Q = camera_points(QUAD, [0.5, 0.2, 0.0], [0.01, 0.02, 0.0])
    assert not np.allclose(region.evaluate(**_args(Q, "points")).s[3:5],
                           desired_set().evaluate(**_args(Q, "points")).s[3:5], rtol=1e-3)


def test_plane_through_the_corners():
    Q = camera_points(QUAD, [0.3, -0.4, 1.0], [0.02, 0.01, -0.03])
    xy, Z = project(Q)
    assert np.allclose(plane_through(xy, Z), plane_of(Q), rtol=1e-10)


@settings(max_examples=15, deadline=None)
@given(poses, st.sampled_from(["points", "on_plane", "polygon"]))
def test_tc_plus_rows_against_a_moving_camera(pose, kind):
    """``tc_plus`` = tc and β = arg(c21) − α: every row against the moving camera, for points, points on their
    plane and the dense polygon; its first six features are tc's."""
    w, turn, t = pose
    rotvec = (Rotation.from_rotvec([0, 0, turn]) * Rotation.from_rotvec(w)).as_rotvec()
    goal = _args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), kind)
    fs = get_feature_set("tc_plus").referenced(**goal)
    Q = camera_points(QUAD, rotvec, t)
    fv = fs.evaluate(**_args(Q, kind))
    assert fv.names[6] == "beta" and fv.names1 == ("x_n", "y_n", "a_n")
    tc = get_feature_set("tc").referenced(**goal).evaluate(**_args(Q, kind))
    assert np.array_equal(fv.s[:6], tc.s) and np.array_equal(fv.L[:6], tc.L)
    assert abs(fv.s[6] - fs.beta_ref) <= math.pi

    def wrapped(P):
        v = _wrapped(fs.evaluate(**_args(P, kind)).s, fv.s)
        v[6] = fv.s[6] + math.remainder(v[6] - fv.s[6], 2.0 * math.pi)
        return v

    assert_rows_close(fv.L, fd_interaction(wrapped, Q), fv.s)
    if kind == "points":  # the loop's call: into preallocated arrays
        out = fs.allocate(4)
        assert fs.evaluate_into(*project(Q), out) is out and np.array_equal(out.L, fv.L)


def test_tc_plus_beta_is_invariant_to_the_image_motions():
    """β does not move with a turn about the optical axis nor with a translation parallel to the object, and at
    the goal it is the reference's (feature error 0)."""
    goal = _args(camera_points(QUAD, [0, 0, 0], [0, 0, 0]), "points")
    fs = get_feature_set("tc_plus").referenced(**goal)
    assert fs.evaluate(**goal).s[6] == pytest.approx(fs.beta_ref, abs=1e-12)
    for rotvec, t in (([0, 0, 2.5], [0, 0, 0]), ([0, 0, -1.0], [0.02, -0.01, 0.05])):
        assert fs.evaluate(**_args(camera_points(QUAD, rotvec, t), "points")).s[6] == pytest.approx(fs.beta_ref,
                                                                                                   abs=1e-9)


def test_tc_plus_beta_tells_a_false_minimum_of_tc():
    """A pose where tc stops from ``tilt 35 turn 170`` (experiments/large_displacements.py, estimator=current:
    the camera 130.7 mm and 34.7° off) has tc's desired values to rounding, and a β 51° from β*."""
    corners = QUAD * [1.0, -1.0]  # in the experiment's object frame (the desired camera frame moved to Z*)
    obj = np.column_stack([corners, np.zeros(4)])

    def view(R, t):
        P = obj @ R.T + t
        return {"points": P[:, :2] / P[:, 2:3], "depths": P[:, 2].copy()}

    goal = view(np.eye(3), np.array([0.0, 0.0, Z_DES]))
    R = Rotation.from_rotvec([0.209890411540947, -0.489931352808741, 0.28908565178454]).as_matrix()
    t = np.array([0.006294442302771, 0.002408833066925, 0.228009552596661])
    fs = get_feature_set("tc_plus").referenced(**goal)
    s, s_star = fs.evaluate(**view(R, t)).s, fs.evaluate(**goal).s
    assert np.linalg.norm(s[:6] - s_star[:6]) < 1e-9
    assert math.degrees(Rotation.from_matrix(R).magnitude()) > 30.0
    assert abs(math.degrees(s[6] - s_star[6])) > 45.0
