from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from vsrun import jit
from vsrun.app.config import _stored
from vsrun.episode.spec import CameraParams
from vsrun.errors import EpisodeError
from vsrun.robot.camera_robot import CameraRobot, q_to_pose
from vsrun.robot.model import load_robot
from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import CameraMount, SceneSpec, TargetSpec
from vsrun.sim.world import World, time_bare_step
from vsrun.vision.detect import detect_markers, marker_masks

CONF = Path(__file__).resolve().parents[1] / "conf"
ARM = yaml.safe_load((CONF / "robot" / "lwr4.yaml").read_text())
FREE = yaml.safe_load((CONF / "robot" / "camera.yaml").read_text())
MOUNT = _stored("camera", "default", CameraParams).mount
TARGET_SPEC = _stored("target", "rectangle", TargetSpec)
Q_INIT = np.array(ARM["q_init"])
SUBSTEPS = 10  # 100 Hz control over a 1 kHz physics step
HEADLESS_GL = os.environ.get("MUJOCO_GL", "").lower() in ("egl", "osmesa")


def _world(obstacles=(), robot="lwr4") -> World:
    return World(SceneSpec(target=TARGET_SPEC, camera=MOUNT, obstacles=list(obstacles), robot=robot))


def test_scripted_joint_velocity_profile_is_tracked():
    world = _world()
    world.reset(Q_INIT)
    amplitude = 0.4 * world.qd_max  # rad/s
    errors, q_exact = [], Q_INIT.copy()
    for k in range(300):  # 3 s
        t = k * SUBSTEPS * world.dt
        qd = amplitude * np.sin(2 * np.pi * 0.5 * t) * np.cos(np.arange(7))
        applied = world.step(qd, SUBSTEPS)
        np.testing.assert_allclose(applied, qd)  # inside every limit: untouched
        q_exact += qd * SUBSTEPS * world.dt
        errors.append(np.abs(world.q - q_exact).max())
    assert max(errors) < 2e-3  # rad
    assert np.median(errors) < 1e-3
    assert np.isclose(world.time, 3.0)


def test_obstacles_follow_waypoints_and_never_move_the_robot():
    # a sphere sweeping straight through the arm's links
    world = _world([ObstacleSpec(0.06, [[0.0, 0.16, -0.5, 0.68], [1.0, 0.16, 0.5, 0.68]])])
    world.reset(np.array(ARM["q_des"]))
    q0 = world.q
    for _ in range(120):
        world.step(np.zeros(7), SUBSTEPS)
        o = world.spec.obstacles[0]
        np.testing.assert_allclose(world.obstacle_centers()[0], o.position(world.time), atol=1e-12)
        np.testing.assert_allclose(world.obstacle_velocities()[0], o.velocity(world.time))
    np.testing.assert_allclose(world.q, q0, atol=1e-6)
    assert world.data.ncon == 0


def test_velocity_interface_is_applied():
    world = _world()
    world.reset(Q_INIT)
    applied = world.step(10 * world.qd_max * np.linspace(-1, 1, 7), SUBSTEPS)
    assert np.isclose(np.max(np.abs(applied) / world.qd_max), 1.0)
    # drive joint 2 into its limit for a long time: it stops there
    for _ in range(200):
        world.step(np.array([0, 2.0, 0, 0, 0, 0, 0]), SUBSTEPS)
    assert world.q[1] <= world.q_max[1] + 1e-3
    assert world.q_reference[1] <= world.q_max[1] + 1e-12
    # the read-only view the control loop reads follows the reference without a copy
    np.testing.assert_array_equal(world.q_reference_view, world.q_reference)
    assert not world.q_reference_view.flags.writeable
    with pytest.raises(EpisodeError, match="finite"):
        world.step(np.full(7, np.nan), SUBSTEPS)
    with pytest.raises(EpisodeError, match="outside the joint limits"):
        world.reset(world.q_max + 0.1)


def test_free_camera_world_integrates_the_twist():
    world = _world(robot="camera")
    q0 = np.array(FREE["q_init"])
    world.reset(q0)
    twist = np.array([0.02, -0.01, 0.03, 0.1, -0.05, 0.2])
    for _ in range(100):
        world.step(twist, SUBSTEPS)
    exact = CameraRobot.integrate(q0, twist, 1.0)
    np.testing.assert_allclose(q_to_pose(world.q), q_to_pose(exact), atol=1e-9)
    np.testing.assert_allclose(world.camera_pose(), q_to_pose(world.q), atol=1e-9)


def _projection(T_cam: np.ndarray, points: np.ndarray, mount: CameraMount) -> np.ndarray:
    X = (points - T_cam[:3, 3]) @ T_cam[:3, :3]
    f = mount.focal_px
    return np.column_stack([mount.width / 2 + f * X[:, 0] / X[:, 2],
                            mount.height / 2 + f * X[:, 1] / X[:, 2]])


@pytest.mark.skipif(not HEADLESS_GL, reason="rendering needs MUJOCO_GL=egl (or osmesa) at mujoco import")
@pytest.mark.parametrize("robot", ["lwr4", "camera"])
def test_render_matches_pinhole_projection(robot):
    world = _world(robot=robot)
    q = Q_INIT if robot == "lwr4" else np.array(FREE["q_init"])
    world.reset(q)
    if robot == "lwr4":
        kin = load_robot(MOUNT.offset)
        kin.update(world.q)
        T = kin.camera_pose()
    else:
        T = q_to_pose(world.q)
    image = world.render()
    assert image.shape == (MOUNT.height, MOUNT.width, 3) and image.dtype == np.uint8
    expected = _projection(T, world.target_corners_world, MOUNT)
    assert (marker_masks(image).sum(axis=(1, 2)) > 100).all()
    np.testing.assert_allclose(detect_markers(image), expected, atol=1.5)
    small = world.render(width=320, height=240)
    assert small.shape == (240, 320, 3)
    world.close()


def test_bare_step_timer():
    assert 0.0 < time_bare_step(SceneSpec(), steps=200) < 1e4


def test_readers_see_the_state_after_the_step():
    """World.step skips mj_forward: camera_pose, n_contacts and contacts refresh what they read."""
    import mujoco

    world = _world()
    world.reset(Q_INIT)
    down = np.zeros(7)
    down[1] = -world.qd_max[1]  # the shoulder brings the camera down onto the table
    for _ in range(30):
        world.step(down, SUBSTEPS)
    full = mujoco.MjData(world.model)
    mujoco.mj_copyData(full, world.model, world.data)
    mujoco.mj_forward(world.model, full)
    assert world.n_contacts == full.ncon > 0 and world.contacts() == [
        (world.model.geom(c.geom1).name, world.model.geom(c.geom2).name) for c in full.contact[: full.ncon]]
    T = world.camera_pose()
    np.testing.assert_array_equal(T[:3, 3], full.site_xpos[world._camera_site])


def test_velocity_interface_kernel_equals_the_limits_module():
    """The compiled velocity interface of World.step equals scale_to_speed_limits then
    enforce_position_limits (vsrun.robot.limits), bit for bit, and refuses non-finite commands."""
    from vsrun.robot.limits import enforce_position_limits, scale_to_speed_limits
    from vsrun.sim import world as world_mod

    kernel = jit.kernel_of(world_mod._velocity_interface)
    if kernel is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(11)
    q_min, q_max, qd_max = -np.full(7, 2.0), np.full(7, 2.0), np.linspace(1.0, 2.0, 7)
    for _ in range(200):
        qd = rng.normal(scale=rng.choice([0.1, 1.0, 5.0]), size=7)
        q = rng.uniform(-2.05, 2.05, size=7)  # some joints beyond their limits (drift)
        ref = enforce_position_limits(q, scale_to_speed_limits(qd, qd_max), q_min, q_max, 0.01)
        out = np.empty(7)
        assert kernel(qd, np.stack([qd_max, q_min, q_max]), q, 0.01, out)
        np.testing.assert_array_equal(out, ref)
    free = np.empty(6)
    assert kernel(np.ones(6), np.stack([np.full(6, 0.5), np.full(6, -np.inf), np.full(6, np.inf)]), np.zeros(6),
                  0.01, free)
    np.testing.assert_array_equal(free, np.full(6, 0.5))
    assert not kernel(np.array([0.0, np.nan, 0.0]), np.stack([np.ones(3), -np.ones(3), np.ones(3)]), np.zeros(3),
                      0.01, np.empty(3))
    w = _world()
    w.reset(Q_INIT)
    with pytest.raises(EpisodeError, match="finite values"):
        w.step(np.full(w.nq, np.inf), 10)
