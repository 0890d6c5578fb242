"""The gradient planner's sensitivity g = γ1 Dᵀ J_P (L̂1J)⁺ e_var against finite differences of the real
robot–obstacle distance on the real robot (Pinocchio kinematics of the LWR 4, the case-1 scene)."""

import numpy as np
import pytest

import vsrun
from vsrun.control.state import StepState
from vsrun.episode.loop import Episode, camera_view
from vsrun.planning.gradient import GradientPlanner
from vsrun.safety.distance import pair_distances

SPEC = vsrun.compose_spec("case1", [])


@pytest.mark.parametrize("side", [np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.3])])
def test_sensitivity_matches_the_distance_rate_of_the_real_motion(side):
    ep = Episode(SPEC)
    robot = ep.robot
    q = np.array(SPEC.q_init, dtype=float)
    robot.update(q)
    elbow = robot.capsules()[3].mean(axis=0)
    side = side / np.linalg.norm(side)
    centre = elbow + side * (robot.capsule_radii[3] + 0.06 + 0.05)
    radii = np.array([0.06])

    state = StepState(robot, 1, ep.control_dt)
    state.update_kinematics(0.0, q)
    xy, Z = camera_view(robot.camera_pose(), ep.corners, ep.camera)
    fv = ep.feature_set.evaluate(points=xy, depths=Z)
    state.xy, state.Z, state.fov_margin_px = xy, Z, ep.camera.fov_margin_px(xy)
    state.L_hat, state.L1_hat = ep.estimator.estimate(fv, xy, Z, None)
    state.s, state.s1 = fv.s, fv.s1
    state.update_obstacles(centre[None], radii, np.zeros((1, 3)))
    ep.controller.prepare(state)
    s1_des = ep.desired.s1.copy()
    ctx = ep.planning_context(state, float(Z.mean()), s1_des)
    planner = GradientPlanner(gamma=3.0)
    g = planner.sensitivity(ctx)

    # independent: the kept-task motion for a desired variance scaled by e^δ, and the real distance rate
    A1p = np.linalg.pinv(state.L1_hat @ state.J)
    idx = list(ep.feature_set.variance_index)

    def distance_rate(delta: float, h: float = 1e-6) -> float:
        target = s1_des.copy()
        target[idx] *= np.exp(delta)
        qd = A1p @ (3.0 * (target - fv.s1))
        robot.update(q + h * qd)
        d_plus = pair_distances(robot.capsules(), robot.capsule_radii, centre[None], radii).surface.min()
        robot.update(q - h * qd)
        d_minus = pair_distances(robot.capsules(), robot.capsule_radii, centre[None], radii).surface.min()
        return (d_plus - d_minus) / (2 * h)

    eps = 1e-4
    g_fd = (distance_rate(eps) - distance_rate(-eps)) / (2 * eps)
    assert abs(g_fd) > 1e-3  # the variance has a lever here: the comparison means something
    assert g == pytest.approx(g_fd, rel=2e-3)
    ep.close()
