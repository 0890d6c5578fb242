"""q_des / q_init follow the target and the camera mount: a run that moves them gets them solved again
(vsrun.app.config.joint_configurations), checked on the real kinematics and through ``vsrun inspect``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from robots import arms
from typer.testing import CliRunner

from vsrun.app.cli import app
from vsrun.app.config import compose_spec
from vsrun.errors import ConfigError
from vsrun.robot.model import load_robot
from vsrun.sim.ik import case_study_poses


def _inspect(*overrides: str) -> dict:
    res = CliRunner().invoke(app, ["inspect", "case1", "--json", *overrides])
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize("overrides", [
    ["target.center=[0.6,0.05,0.32]"], ["target.yaw_deg=160"], ["target.depth_des=0.3"],
    ["camera.offset=[0.01,0,0.08]"], ["robot=camera", "target.center=[0.5,-0.05,0.3]"],
])
def test_moved_target_or_mount_gets_its_own_configurations(overrides):
    spec = compose_spec("case1", overrides)
    default = compose_spec("case1", [o for o in overrides if o.startswith("robot=")])
    assert not np.allclose(spec.q_des, default.q_des)
    info = _inspect(*overrides)
    T_des, T_init = case_study_poses(spec.scene.target, info["depth_des"])
    np.testing.assert_allclose(info["camera_pose_des"], T_des, atol=1e-7)
    np.testing.assert_allclose(info["camera_pose_init"], T_init, atol=1e-7)
    assert info["target_in_view_des"] and info["target_in_view_init"]
    if "target.depth_des=0.3" not in overrides:  # same relative view: the same desired features (eq. 30)
        np.testing.assert_allclose(info["s_des"], _inspect()["s_des"], atol=1e-7)


def test_defaults_keep_the_stored_configurations():
    from vsrun.app.config import _stored
    from vsrun.episode.spec import RobotParams

    stored = _stored("robot", "lwr4", RobotParams)
    spec = compose_spec("case1", ["target=quad"])  # size and shape do not move the desired pose
    np.testing.assert_array_equal(spec.q_des, stored.q_des)
    np.testing.assert_array_equal(spec.q_init, stored.q_init)


def test_own_configurations_are_kept():
    q = [0.0, -0.5, 0.0, 1.2, 0.0, -1.5, 0.1]
    spec = compose_spec("case1", ["target.center=[0.6,0.05,0.32]", f"robot.q_des={q}"])
    np.testing.assert_array_equal(spec.q_des, q)


def test_unreachable_target_names_the_keys():
    with pytest.raises(ConfigError, match="target.center"):
        compose_spec("case1", ["target.center=[2.5,0,0.3]"])
    res = CliRunner().invoke(app, ["run", "target.center=[2.5,0,0.3]", "record=off"])
    assert res.exit_code == 2 and "target.center" in res.stderr


@arms
def test_arm_reaches_the_solved_pose(name):
    spec = compose_spec("case1", [f"robot={name}", "camera.offset=[0,0.02,0.07]", "target.yaw_deg=150"])
    robot = load_robot(spec.scene.camera.offset, spec.scene.model)
    T_des, _ = case_study_poses(spec.scene.target, spec.estimator.z_des)
    robot.update(spec.q_des)
    np.testing.assert_allclose(robot.camera_pose(), T_des, atol=1e-7)
    assert np.all(spec.q_des > robot.q_min) and np.all(spec.q_des < robot.q_max)
