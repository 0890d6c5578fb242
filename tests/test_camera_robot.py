from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsrun.robot.camera_robot import CameraRobot, pose_to_q, q_to_pose

ROBOT = CameraRobot()
six = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).map(np.array)


@settings(max_examples=50, deadline=None)
@given(six, six)
def test_integration_is_the_se3_exponential_of_the_local_twist(q, twist):
    q = q * np.array([1, 1, 1, 2.5, 2.5, 2.5]) / np.sqrt(3)
    T = q_to_pose(q)
    # many small steps of a constant twist = one exact step
    small = q.copy()
    for _ in range(100):
        small = CameraRobot.integrate(small, twist, 0.01)
    big = CameraRobot.integrate(q, twist, 1.0)
    np.testing.assert_allclose(q_to_pose(small), q_to_pose(big), atol=1e-9)
    # the twist is expressed in the camera frame: T⁻¹ T' = exp(twist dt)
    rel = pin.SE3(T).actInv(pin.SE3(q_to_pose(big)))
    np.testing.assert_allclose(pin.log6(rel).vector, twist, atol=1e-9)
    np.testing.assert_allclose(q_to_pose(pose_to_q(T)), T, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(six, st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3).map(np.array))
def test_point_jacobian_against_finite_differences(q, p_local):
    ROBOT.update(q)
    T = ROBOT.camera_pose()
    p = T[:3, :3] @ p_local + T[:3, 3]
    J = ROBOT.point_jacobian(0, p)
    h = 1e-6
    fd = np.zeros((3, 6))
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        Tp, Tm = q_to_pose(CameraRobot.integrate(q, e, 1.0)), q_to_pose(CameraRobot.integrate(q, -e, 1.0))
        fd[:, i] = (Tp[:3, :3] @ p_local + Tp[:3, 3] - Tm[:3, :3] @ p_local - Tm[:3, 3]) / (2 * h)
    np.testing.assert_allclose(J, fd, atol=1e-7)
    np.testing.assert_array_equal(ROBOT.camera_jacobian(), np.eye(6))


def test_interface_matches_the_arm():
    ROBOT.update(np.zeros(6))
    assert ROBOT.nq == 6 and len(ROBOT.joint_names) == 6
    caps = ROBOT.capsules()
    assert caps.shape == (1, 2, 3) and ROBOT.capsule_names == ["camera_body"]
    assert np.all(caps[0, :, 2] < 0)  # the housing sits behind the lens (camera z is the optical axis)
    np.testing.assert_allclose(ROBOT.link_direction(0), [0, 0, 1])
    assert np.isclose(np.linalg.norm(ROBOT.joint_axis(0)), 1.0)
    assert np.all(np.isinf(ROBOT.q_max)) and np.all(ROBOT.qd_max > 0)


def test_kernels_equal_numpy():
    from vsrun import jit
    from vsrun.robot import camera_robot

    if jit.kernel_of(camera_robot._pose) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(4)
    for _ in range(50):
        q, p = rng.normal(size=6), rng.normal(size=3)
        ROBOT.update(q)
        got = (ROBOT.camera_pose(), ROBOT.capsules(), ROBOT.point_jacobian(0, p))
        with jit.disabled():
            ROBOT.update(q)
            ref = (ROBOT.camera_pose(), ROBOT.capsules(), ROBOT.point_jacobian(0, p))
        for a, b in zip(got, ref, strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
