from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from robots import CONFIGS, arm, arms

from vsrun.app.config import _stored
from vsrun.episode.spec import CameraParams
from vsrun.sim.ik import case_study_poses, solve_camera_pose
from vsrun.sim.scene import TargetSpec, target_corners

CONF = Path(__file__).resolve().parents[1] / "conf"


def _yaml(*parts):
    return yaml.safe_load((CONF.joinpath(*parts)).read_text())


@arms
def test_ik_reaches_a_reachable_pose_within_limits(name):
    robot = arm(name)
    seed = np.array(CONFIGS[name]["ik_seed"])
    q_goal = seed + np.array([0.3, 0.2, -0.3, -0.2, 0.4, 0.3, -0.5])[: robot.nq]
    robot.update(q_goal)
    T = robot.camera_pose()
    res = solve_camera_pose(robot, T, seed)
    assert res.converged and res.error < 1e-9
    assert np.all(res.q >= robot.q_min) and np.all(res.q <= robot.q_max)
    robot.update(res.q)
    np.testing.assert_allclose(robot.camera_pose(), T, atol=1e-9)


@arms
def test_stored_case_study_configurations(name):
    """conf/robot/<arm>.yaml reproduces the desired and initial camera poses, well inside the joint limits.

    Regenerate them with ``python -m vsrun.sim.ik``.
    """
    target, mount = _stored("target", "rectangle", TargetSpec), _stored("camera", "default", CameraParams).mount
    free = _yaml("robot", "camera.yaml")
    assert target.depth_des == 0.2422
    T_des, T_init = case_study_poses(target, target.depth_des)
    robot = arm(name, mount.offset)
    for key, T in (("q_des", T_des), ("q_init", T_init)):
        q = np.array(CONFIGS[name][key])
        # well inside the limits: in the middle 85 % of each joint's range
        margin = np.minimum(q - robot.q_min, robot.q_max - q) / (robot.q_max - robot.q_min)
        assert np.all(margin > 0.075), (key, margin)
        robot.update(q)
        np.testing.assert_allclose(robot.camera_pose(), T, atol=1e-7)
    np.testing.assert_allclose(np.array(free["q_des"])[:3], T_des[:3, 3], atol=1e-8)
    # desired: parallel, centred, at the depth of eq. (30), long side along camera x
    corners_cam = (target_corners(target) - T_des[:3, 3]) @ T_des[:3, :3]
    np.testing.assert_allclose(corners_cam[:, 2], 0.2422, atol=1e-12)
    np.testing.assert_allclose(corners_cam[:, :2].mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.ptp(corners_cam[:, 0]), target.width)
    # initial: clearly displaced, every corner in view with a margin
    X = (target_corners(target) - T_init[:3, 3]) @ T_init[:3, :3]
    u = mount.width / 2 + mount.focal_px * X[:, 0] / X[:, 2]
    v = mount.height / 2 + mount.focal_px * X[:, 1] / X[:, 2]
    margin = min(u.min(), v.min(), mount.width - u.max(), mount.height - v.max())
    assert margin > 50.0
    assert np.linalg.norm(T_init[:3, 3] - T_des[:3, 3]) > 0.05
