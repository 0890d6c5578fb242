"""StepState: the per-step kinematics and obstacle distances, filled in place, and the Interaction that the
controller's prepare() fills in place once per step (eq. 20)."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun import jit
from vsrun.control.controllers.base import ControllerContext, make_controller
from vsrun.control.params import ControllerParams
from vsrun.control.state import StepState
from vsrun.robot.model import load_robot
from vsrun.safety.distance import closest_points
from vsrun.safety.proximity import nu
from vsrun.vision.camera import PinholeCamera

ROBOT = load_robot((0.0, 0.0, 0.06))
RADII = np.array([0.06, 0.04])


def _controller(**kw):
    nq = ROBOT.nq
    return make_controller(ControllerParams(**kw), ControllerContext(
        n_features=6, n_kept=3, partitioned=True, q_posture=np.zeros(nq), q_min=ROBOT.q_min, q_max=ROBOT.q_max,
        qd_max=ROBOT.qd_max, dt=0.01, camera=PinholeCamera.from_fovy(45.0, 640, 480), n_obstacles=2,
        n_capsules=len(ROBOT.capsule_radii)))


def test_step_state_matches_closest_points_and_keeps_its_buffers():
    state = StepState(ROBOT, 2, 0.01)
    buffers = [state.q, state.J, state.ends, state.centers, state.distances, state.D, state.closest_capsule]
    rng = np.random.default_rng(7)
    for step in range(5):
        q = ROBOT.q_min + rng.uniform(size=7) * (ROBOT.q_max - ROBOT.q_min)
        centers = rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.2], size=(2, 3))
        state.update_kinematics(0.01 * step, q)
        state.update_obstacles(centers, RADII, np.zeros((2, 3)))
        assert all(a is b for a, b in zip(buffers, [state.q, state.J, state.ends, state.centers, state.distances,
                                                    state.D, state.closest_capsule], strict=True))
        np.testing.assert_array_equal(state.J, ROBOT.camera_jacobian())
        for m, prox in enumerate(closest_points(ROBOT, centers, RADII)):
            assert state.closest_capsule[m] == prox.capsule
            assert state.distances[m] == prox.distance
            np.testing.assert_array_equal(state.D[m], prox.D)
            J = state.closest_jacobian(m)
            np.testing.assert_array_equal(J, prox.J_P)
            assert np.shares_memory(state.closest_jacobian(m), J)  # cached for the step


def test_prepare_fills_the_interaction_in_place():
    state = StepState(ROBOT, 2, 0.01)
    it = state.interaction
    arrays = (it.nu1, it.repels, it.anticipated)
    state.distances[:] = [0.12, 0.5]
    state.D[:] = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    state.obstacle_velocity[:] = [[0.2, 0.0, 0.0], [0.0, 0.0, 0.0]]  # the first closes in at 0.2 m/s
    paper, anticipating = _controller(), _controller(anticipation_s=0.25)
    for ctl, d in ((paper, [0.12, 0.5]), (anticipating, [0.07, 0.5]), (paper, [0.12, 0.5])):
        p = ctl.params
        assert ctl.prepare(state) is it
        assert all(a is b for a, b in zip((it.nu1, it.repels, it.anticipated), arrays, strict=True))
        np.testing.assert_allclose(it.distances, d, rtol=1e-15)
        np.testing.assert_array_equal(it.nu1, [nu(x, p.nu1) for x in it.distances])
        assert it.nu2 == nu(min(it.distances), p.nu2)
        assert it.nu1_max == it.nu1.max()
        np.testing.assert_array_equal(it.repels, it.distances < ctl._repulsion_reach)
        np.testing.assert_array_equal(state.distances, [0.12, 0.5])  # anticipation never writes the measured ones


def test_prepare_without_obstacles():
    it = _controller().prepare(StepState(ROBOT, 0, 0.01))
    assert it.nu2 == 0.0 and it.nu1_max == 0.0 and it.nu1.shape == (0,)


@pytest.mark.parametrize("margin,factor", [(100.0, 1.0), (10.0, 0.5), (-3.0, 0.0)])
def test_fov_guard_scales_nu2(margin, factor):
    state = StepState(ROBOT, 2, 0.01)
    state.distances[:] = [0.1, 0.4]
    state.fov_margin_px = margin
    ctl = _controller(fov_guard_px=20.0)
    assert ctl.prepare(state).nu2 == nu(0.1, ctl.params.nu2) * factor


def test_obstacle_velocity_by_finite_differences():
    """update_obstacles without a velocity: (centres − last centres) / dt, zero at the first call; read-only
    centres (World's view) are accepted; the kernel equals its numpy reference bit for bit."""
    from vsrun.control import state as state_mod

    state = StepState(ROBOT, 2, 0.01)
    state.update_kinematics(0.0, 0.5 * (ROBOT.q_min + ROBOT.q_max))
    rng = np.random.default_rng(3)
    previous = None
    for _ in range(20):
        centers = rng.uniform([-0.6, -0.6, 0.2], [0.6, 0.6, 1.2], size=(2, 3))
        view = centers.view()
        view.flags.writeable = False
        state.update_obstacles(view, RADII)
        expected = np.zeros((2, 3)) if previous is None else (centers - previous) / 0.01
        np.testing.assert_array_equal(state.obstacle_velocity, expected)
        np.testing.assert_array_equal(state.centers, centers)
        previous = centers
    kernel = jit.kernel_of(state_mod._finite_difference_same_shape)
    if kernel is None:
        return  # VSRUN_JIT=0: the reference ran above
    for _ in range(100):
        current, before = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        prev_ref, rate_ref = before.copy(), np.empty((3, 3))
        state_mod.finite_difference_numpy(current, prev_ref, 0.004, rate_ref)
        prev, rate = before.copy(), np.empty((3, 3))
        kernel(current, prev, 0.004, rate)
        np.testing.assert_array_equal(rate, rate_ref)
        np.testing.assert_array_equal(prev, prev_ref)


def test_capsule_obstacles_velocity_of_the_closest_axis_point():
    """update_obstacle_segments: O is the obstacle's axis point closest to the robot, and its velocity that of
    the segment's material point there, (1 − u) v_a + u v_b: the derivative of that point of the real motion
    (a rotating, translating capsule, by central differences), given or by finite differences."""
    q = 0.5 * (ROBOT.q_min + ROBOT.q_max)
    state = StepState(ROBOT, 2, 0.01)
    state.update_kinematics(0.0, q)
    w, v = np.array([0.0, 0.3, 2.0]), np.array([0.4, -0.2, 0.1])

    def axes(t):
        c, s = np.cos(w[2] * t), np.sin(w[2] * t)
        a = np.array([0.4, -0.3, 0.8]) + v * t
        segs = np.array([[a, a + 0.25 * np.array([c, s, 0.3])], [[0.1, 0.5, 0.5]] * 2])  # a capsule, a sphere
        return segs

    def ends_velocity(t, h=1e-6):
        return (axes(t + h) - axes(t - h)) / (2 * h)

    state.update_obstacle_segments(axes(0.2), RADII, ends_velocity(0.2))
    u = state._axis_param[np.arange(2), state.closest_capsule]
    point = lambda t: (1 - u[0]) * axes(t)[0, 0] + u[0] * axes(t)[0, 1]  # noqa: E731
    np.testing.assert_allclose(state.centers[0], point(0.2), atol=1e-12)
    np.testing.assert_allclose(state.obstacle_velocity[0], (point(0.2 + 1e-6) - point(0.2 - 1e-6)) / 2e-6, atol=1e-6)
    np.testing.assert_allclose(state.obstacle_velocity[1], 0.0)
    np.testing.assert_allclose(state.centers[1], [0.1, 0.5, 0.5])
    # finite differences: zero at the first call, then (ends − last ends) / dt per end
    fd = StepState(ROBOT, 2, 0.01)
    fd.update_kinematics(0.0, q)
    fd.update_obstacle_segments(axes(0.19), RADII)
    np.testing.assert_array_equal(fd.obstacle_velocity, 0.0)
    fd.update_obstacle_segments(axes(0.2), RADII)
    np.testing.assert_allclose(fd.segment_velocity, (axes(0.2) - axes(0.19)) / 0.01, atol=1e-12)
    np.testing.assert_allclose(fd.obstacle_velocity[0], state.obstacle_velocity[0], atol=0.05)


def test_servo_reference_is_kept_beside_q():
    """``q_ref`` (the servo's reference, the environment rows' tracking error q_ref − q) is copied in place,
    and is ``q`` itself when the caller knows none."""
    state = StepState(ROBOT, 0, 0.01)
    buffer = state.q_ref
    q = 0.5 * (ROBOT.q_min + ROBOT.q_max)
    state.update_kinematics(0.0, q, q + 0.01)
    assert state.q_ref is buffer
    np.testing.assert_array_equal(state.q_ref - state.q, np.full(ROBOT.nq, 0.01))
    state.update_kinematics(0.01, q)
    np.testing.assert_array_equal(state.q_ref, q)
