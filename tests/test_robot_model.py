"""Pinocchio kinematics (RobotModel) against MuJoCo's, on the same MJCF, and against finite differences."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsrun.errors import ModelError
from vsrun.robot.model import CAMERA_SITE, capsule_table, load_robot, robot_spec
from vsrun.sim.scene import CameraMount, SceneSpec, build_scene

OFFSET = (0.012, -0.021, 0.063)
ROBOT = load_robot(OFFSET)
MJ = robot_spec(OFFSET).compile()
MJ_DATA = mujoco.MjData(MJ)
TOL = 1e-9

unit = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)


def _q(u) -> np.ndarray:
    return ROBOT.q_min + np.asarray(u) * (ROBOT.q_max - ROBOT.q_min)


def _placement(frame: int) -> pin.SE3:
    """A frame's world placement at the last update (RobotModel itself reads only the joint placements)."""
    pin.updateFramePlacements(ROBOT.model, ROBOT.data)
    return ROBOT.data.oMf[frame].copy()


def _mj(q: np.ndarray) -> mujoco.MjData:
    MJ_DATA.qpos[:] = q
    mujoco.mj_forward(MJ, MJ_DATA)
    return MJ_DATA


def test_tables_of_the_mjcf():
    deg = np.degrees
    np.testing.assert_allclose(deg(ROBOT.q_max), [170, 120, 170, 120, 170, 120, 170], atol=1e-6)
    np.testing.assert_allclose(ROBOT.q_min, -ROBOT.q_max)
    np.testing.assert_allclose(deg(ROBOT.qd_max), [110, 110, 128, 128, 204, 184, 184], atol=1e-6)
    assert ROBOT.joint_names == [f"joint{i}" for i in range(1, 8)]
    assert ROBOT.capsule_names[-1] == "camera_body"
    np.testing.assert_array_equal(ROBOT.capsule_link, [1, 2, 3, 4, 5, 6, 7, 8])
    assert np.all((ROBOT.capsule_radii >= 0.02) & (ROBOT.capsule_radii <= 0.07))
    moving = MJ.body_mass[MJ.body("link1").id:].sum()
    assert 15.0 < moving < 17.0
    assert np.all(MJ.body_gravcomp[MJ.body("link1").id:] == 1.0)
    ROBOT.update(np.zeros(7))
    flange = _placement(ROBOT.model.getFrameId("flange")).translation
    np.testing.assert_allclose(flange, [0, 0, 1.1785], atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(unit)
def test_forward_kinematics_and_jacobians_match_mujoco(u):
    q = _q(u)
    ROBOT.update(q)
    d = _mj(q)
    jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
    for name in [f"link{i}" for i in range(1, 8)] + ["camera_mount"]:
        b = MJ.body(name).id
        oMf = _placement(ROBOT.model.getFrameId(name, pin.BODY))
        np.testing.assert_allclose(oMf.translation, d.xpos[b], atol=TOL)
        np.testing.assert_allclose(oMf.rotation, d.xmat[b].reshape(3, 3), atol=TOL)
        mujoco.mj_jacBody(MJ, d, jacp, jacr, b)  # world axes, at the body origin
        J = pin.getFrameJacobian(ROBOT.model, ROBOT.data, ROBOT.model.getFrameId(name, pin.BODY),
                                 pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(J, np.vstack([jacp, jacr]), atol=TOL)
    s = MJ.site(CAMERA_SITE).id
    T = ROBOT.camera_pose()
    R = d.site_xmat[s].reshape(3, 3)
    np.testing.assert_allclose(T[:3, 3], d.site_xpos[s], atol=TOL)
    np.testing.assert_allclose(T[:3, :3], R, atol=TOL)
    mujoco.mj_jacSite(MJ, d, jacp, jacr, s)
    # camera twist in the camera frame: rotate MuJoCo's world-axes Jacobian by Rᵀ
    np.testing.assert_allclose(ROBOT.camera_jacobian(), np.vstack([R.T @ jacp, R.T @ jacr]), atol=TOL)
    # the rendering camera is the vision frame rotated 180 deg about x
    cam = d.cam_xmat[MJ.camera("eye").id].reshape(3, 3)
    np.testing.assert_allclose(cam, R @ np.diag([1.0, -1.0, -1.0]), atol=TOL)


@settings(max_examples=25, deadline=None)
@given(unit)
def test_capsules_axes_and_directions_match_mujoco(u):
    q = _q(u)
    ROBOT.update(q)
    d = _mj(q)
    ends = ROBOT.capsules()
    for k, name in enumerate(ROBOT.capsule_names):
        g = MJ.geom(name).id
        half = d.geom_xmat[g].reshape(3, 3)[:, 2] * MJ.geom_size[g, 1]
        mj_ends = {tuple(np.round(d.geom_xpos[g] + s * half, 9)) for s in (-1, 1)}
        assert {tuple(np.round(e, 9)) for e in ends[k]} == mj_ends
        body = MJ.geom_bodyid[g]
        # towards the tip: end 1 is further along the body's z axis
        assert (ends[k, 1] - ends[k, 0]) @ d.xmat[body].reshape(3, 3)[:, 2] > 0
        np.testing.assert_allclose(np.linalg.norm(ROBOT.link_direction(k)), 1.0)
        jnt = MJ.joint(f"joint{min(ROBOT.capsule_link[k], 7)}").id
        axis = ROBOT.joint_axis(k)
        np.testing.assert_allclose(axis, d.xaxis[jnt], atol=TOL)


def _log_relative(T0: np.ndarray, T1: np.ndarray) -> np.ndarray:
    return pin.log6(pin.SE3(T0).actInv(pin.SE3(T1))).vector


@settings(max_examples=15, deadline=None)
@given(unit)
def test_camera_jacobian_is_the_camera_twist(u):
    q = _q(u) * 0.95
    ROBOT.update(q)
    J = ROBOT.camera_jacobian()
    h = 1e-6
    fd = np.zeros((6, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        ROBOT.update(q + dq)
        Tp = ROBOT.camera_pose()
        ROBOT.update(q - dq)
        Tm = ROBOT.camera_pose()
        # twist in the camera frame: log of the relative pose, central difference
        fd[:, i] = (_log_relative(Tm, Tp)) / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-7)


@settings(max_examples=15, deadline=None)
@given(unit, st.integers(0, 7), st.lists(st.floats(-0.1, 0.1), min_size=3, max_size=3))
def test_point_jacobian_against_finite_differences(u, k, local_offset):
    q = _q(u) * 0.95
    bodies = [c.body for c in capsule_table(MJ)]
    fid = ROBOT.model.getFrameId(bodies[k], pin.BODY)
    ROBOT.update(q)
    oMb = _placement(fid)
    p_local = np.asarray(local_offset)
    J = ROBOT.point_jacobian(k, oMb.act(p_local))
    h = 1e-6
    fd = np.zeros((3, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        ROBOT.update(q + dq)
        pp = _placement(fid).act(p_local)
        ROBOT.update(q - dq)
        pm = _placement(fid).act(p_local)
        fd[:, i] = (pp - pm) / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-7)
    out = np.empty((3, 7))
    ROBOT.update(q)
    assert ROBOT.point_jacobian(k, oMb.act(p_local), out=out) is out


def test_camera_offset_is_applied_identically_in_the_scene():
    """The offset goes through MjSpec into the episode's scene and through the frames into Pinocchio."""
    scene = build_scene(SceneSpec(camera=CameraMount(offset=OFFSET)))
    d = mujoco.MjData(scene)
    q = np.array([0.3, -0.4, 0.2, 1.1, -0.5, -0.9, 0.7])
    d.qpos[:7] = q
    mujoco.mj_forward(scene, d)
    ROBOT.update(q)
    T = ROBOT.camera_pose()
    s = scene.site(CAMERA_SITE).id
    np.testing.assert_allclose(T[:3, 3], d.site_xpos[s], atol=TOL)
    np.testing.assert_allclose(T[:3, :3], d.site_xmat[s].reshape(3, 3), atol=TOL)
    flange = _placement(ROBOT.model.getFrameId("flange"))
    np.testing.assert_allclose(flange.actInv(T[:3, 3]), OFFSET, atol=1e-12)
    # a different offset moves both the same way; zero offset puts the camera on the flange
    zero = load_robot()
    zero.update(q)
    np.testing.assert_allclose(zero.camera_pose()[:3, 3], flange.translation, atol=1e-12)


def test_robots_built_from_the_cache_are_independent_and_equal_a_fresh_build():
    """load_robot keeps the built models per file and offset: a second robot shares none of the first's
    state, and equals one built without the cache (every frame placement, limit and capsule)."""
    from vsrun.robot.model import _built

    q = np.array([0.3, -0.4, 0.2, 1.1, -0.5, -0.9, 0.7])
    first, second = load_robot(OFFSET), load_robot(OFFSET)
    _built.cache_clear()
    fresh = load_robot(OFFSET)
    assert first.model is not second.model and first.data is not second.data
    first.model.velocityLimit[:] = 0.0
    for robot in (second, fresh):
        robot.update(q)
    np.testing.assert_array_equal(second.camera_pose(), fresh.camera_pose())
    np.testing.assert_array_equal(second.qd_max, fresh.qd_max)
    np.testing.assert_array_equal(second.model.velocityLimit, fresh.model.velocityLimit)
    for a, b in zip(second.model.frames, fresh.model.frames, strict=True):
        np.testing.assert_array_equal(a.placement.homogeneous, b.placement.homogeneous)
    assert second.capsule_names == fresh.capsule_names
    assert not np.array_equal(load_robot().camera_pose(), load_robot(OFFSET).camera_pose())


def test_out_buffers_and_errors():
    ROBOT.update(np.zeros(7))
    out = np.empty((6, 7))
    assert ROBOT.camera_jacobian(out=out) is out
    caps = np.empty((8, 2, 3))
    assert ROBOT.capsules(out=caps) is caps
    with pytest.raises(ModelError, match="not found"):
        load_robot(path="/nonexistent/robot.xml")
    with pytest.raises(ModelError, match="camera offset"):
        load_robot(camera_offset=(0.0, 0.1))


def test_kinematics_kernels_equal_numpy():
    """The compiled kinematics (camera pose, LOCAL camera Jacobian, capsule ends, J_P) against the numpy and
    Pinocchio reference path of VSRUN_JIT=0."""
    from vsrun import jit
    from vsrun.robot import model

    if jit.kernel_of(model._kinematics) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(3)
    for _ in range(50):
        q, k, p = _q(rng.uniform(size=7)), int(rng.integers(8)), rng.normal(scale=0.5, size=3)
        ROBOT.update(q)
        got = (ROBOT.camera_pose(), ROBOT.camera_jacobian(), ROBOT.capsules(), ROBOT.point_jacobian(k, p))
        with jit.disabled():
            ROBOT.update(q)
            ref = (ROBOT.camera_pose(), ROBOT.camera_jacobian(), ROBOT.capsules(), ROBOT.point_jacobian(k, p))
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_placement_views_follow_pinocchio_and_survive_copies():
    """update() reads Pinocchio's joint placements and Jacobians through views of its data; a copy (pickle,
    deepcopy: sweep workers) binds its own."""
    import copy
    import pickle

    q = _q(np.full(7, 0.3))
    ROBOT.update(q)
    for j in range(ROBOT.model.njoints):
        M = ROBOT.data.oMi[j]
        np.testing.assert_array_equal(ROBOT._placements[j], np.concatenate([M.rotation.ravel("F"), M.translation]))
    np.testing.assert_array_equal(ROBOT._J_world_T.T, ROBOT.data.J)
    for twin in (copy.deepcopy(ROBOT), pickle.loads(pickle.dumps(ROBOT))):
        np.testing.assert_array_equal(twin.capsules(), ROBOT.capsules())
        twin.update(np.zeros(7))
        assert not np.array_equal(twin.capsules(), ROBOT.capsules())  # its own data, not the original's
        ROBOT.update(np.zeros(7))
        np.testing.assert_array_equal(twin.capsules(), ROBOT.capsules())
        np.testing.assert_array_equal(twin.camera_jacobian(), ROBOT.camera_jacobian())
        ROBOT.update(q)


def test_the_base_link_never_moves_along_the_vertical():
    """Link 1 (capsule 0) turns about the world z axis only (joint 1, RZ, upright base): row z of its J_P is
    exactly 0 at any q, on the numpy and the compiled path (the environment barriers skip its floor row on
    that ground). No other capsule has a fixed axis."""
    from vsrun import jit

    assert ROBOT.capsule_fixed_axis == (2,) + (-1,) * (len(ROBOT.capsule_radii) - 1)
    rng = np.random.default_rng(8)
    for _ in range(50):
        q, p = _q(rng.uniform(size=7)), rng.normal(scale=0.5, size=3)
        ROBOT.update(q)
        assert not ROBOT.point_jacobian(0, p)[2].any()
        with jit.disabled():
            ROBOT.update(q)
            assert not ROBOT.point_jacobian(0, p)[2].any()
