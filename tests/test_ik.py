from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from vsrun.robot.model import load_robot
from vsrun.sim.ik import ELBOW_UP_SEED, case_study_poses, solve_camera_pose
from vsrun.sim.scene import CameraMount, TargetSpec, target_corners

CONF = Path(__file__).resolve().parents[1] / "conf"


def _yaml(*parts):
    return yaml.safe_load((CONF.joinpath(*parts)).read_text())


def test_ik_reaches_a_reachable_pose_within_limits():
    robot = load_robot((0.0, 0.0, 0.06))
    q_goal = ELBOW_UP_SEED + np.array([0.3, 0.2, -0.3, -0.2, 0.4, 0.3, -0.5])
    robot.update(q_goal)
    T = robot.camera_pose()
    res = solve_camera_pose(robot, T, ELBOW_UP_SEED)
    assert res.converged and res.error < 1e-9
    assert np.all(res.q >= robot.q_min) and np.all(res.q <= robot.q_max)
    robot.update(res.q)
    np.testing.assert_allclose(robot.camera_pose(), T, atol=1e-9)


def test_stored_case_study_configurations():
    """conf/robot/lwr4.yaml reproduces the desired and initial camera poses.

    Regenerate them with ``python -m vsrun.sim.ik``.
    """
    t, cam, arm, free = _yaml("target", "rectangle.yaml"), _yaml("camera", "default.yaml"), \
        _yaml("robot", "lwr4.yaml"), _yaml("robot", "camera.yaml")
    target = TargetSpec(width=t["width"], height=t["height"], center=t["center"], yaw_deg=t["yaw_deg"])
    assert t["depth_des"] == 0.2422
    T_des, T_init = case_study_poses(target, t["depth_des"])
    robot = load_robot(cam["offset"])
    for key, T in (("q_des", T_des), ("q_init", T_init)):
        q = np.array(arm[key])
        assert np.all(np.abs(q) < 0.85 * robot.q_max), key  # well inside the limits
        assert abs(np.degrees(q[6])) < 150.0, key  # q7 far from 180 deg (docs/derivations.md)
        robot.update(q)
        np.testing.assert_allclose(robot.camera_pose(), T, atol=1e-7)
    np.testing.assert_allclose(np.array(free["q_des"])[:3], T_des[:3, 3], atol=1e-8)
    # desired: parallel, centred, at the depth of eq. (30), long side along camera x
    corners_cam = (target_corners(target) - T_des[:3, 3]) @ T_des[:3, :3]
    np.testing.assert_allclose(corners_cam[:, 2], 0.2422, atol=1e-12)
    np.testing.assert_allclose(corners_cam[:, :2].mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.ptp(corners_cam[:, 0]), t["width"])
    # initial: clearly displaced, every corner in view with a margin
    mount = CameraMount(fovy_deg=cam["fovy_deg"], width=cam["width"], height=cam["height"])
    X = (target_corners(target) - T_init[:3, 3]) @ T_init[:3, :3]
    u = mount.width / 2 + mount.focal_px * X[:, 0] / X[:, 2]
    v = mount.height / 2 + mount.focal_px * X[:, 1] / X[:, 2]
    margin = min(u.min(), v.min(), mount.width - u.max(), mount.height - v.max())
    assert margin > 50.0
    assert np.linalg.norm(T_init[:3, 3] - T_des[:3, 3]) > 0.05
