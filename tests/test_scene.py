from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import (
    CameraMount,
    SceneSpec,
    TargetSpec,
    build_scene,
    camera_pose_over_target,
    name_prefix,
    target_corners,
)

OBSTACLES = [ObstacleSpec(0.06, [[0.0, 1.0, 0.0, 0.5]]), ObstacleSpec(0.1, [[0.0, -1.0, 0.0, 0.5]])]


def test_arm_scene_contents():
    spec = SceneSpec(obstacles=OBSTACLES, camera=CameraMount(fovy_deg=50.0, width=800, height=600))
    m = build_scene(spec)
    assert m.nq == 7 and m.nu == 7 and m.nmocap == 2
    assert m.opt.timestep == 0.001
    assert m.cam("eye").fovy[0] == 50.0
    assert m.vis.global_.offwidth >= 800 and m.vis.global_.offheight >= 600
    for i, o in enumerate(OBSTACLES):
        g = m.geom(f"obstacle{i}")
        assert g.contype[0] == 0 and g.conaffinity[0] == 0  # seen, never felt
        assert g.size[0] == o.radius
        assert m.body_mocapid[m.body(f"obstacle{i}").id] >= 0
    for name in ("target_face", "target_corner0"):
        assert m.geom(name).contype[0] == 0 and m.geom(name).conaffinity[0] == 0


def test_free_camera_scene():
    m = build_scene(SceneSpec(robot="camera"))
    assert m.nq == 0 and m.nu == 0 and m.nmocap == 1
    p = name_prefix("camera")
    m.site(p + "camera")
    m.camera(p + "eye")


def test_target_corners_are_a_rectangle_on_the_face():
    t = TargetSpec(width=0.16, height=0.10, center=[0.5, 0.1, 0.3], yaw_deg=30.0)
    c = target_corners(SceneSpec(target=t))
    assert len({tuple(np.round(p, 12)) for p in c}) == 4
    np.testing.assert_allclose(c.mean(axis=0), t.center)
    np.testing.assert_allclose(c[:, 2], 0.3)
    np.testing.assert_allclose(np.linalg.norm(c[1] - c[0]), 0.16)
    np.testing.assert_allclose(np.linalg.norm(c[2] - c[1]), 0.10)
    long_side = (c[1] - c[0]) / 0.16
    np.testing.assert_allclose(long_side, [np.cos(np.pi / 6), np.sin(np.pi / 6), 0], atol=1e-12)
    # the rendered corner markers sit on the corners
    m = build_scene(SceneSpec(target=t))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for i in range(4):
        np.testing.assert_allclose(d.geom(f"target_corner{i}").xpos[:2], c[i, :2], atol=1e-12)


def test_camera_pose_over_target():
    t = TargetSpec(yaw_deg=180.0)
    T = camera_pose_over_target(t, 0.2422)
    np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    X = (target_corners(t) - T[:3, 3]) @ T[:3, :3]
    np.testing.assert_allclose(X[:, 2], 0.2422)
    np.testing.assert_allclose(np.abs(X[:, 0]), 0.08)  # long side along camera x
    np.testing.assert_allclose(np.abs(X[:, 1]), 0.05)


@pytest.mark.parametrize(("build", "message"), [
    (lambda: SceneSpec(robot=""), "robot.name"),
    (lambda: SceneSpec(robot="ur5", model="/nonexistent/ur5.xml"), "robot.model"),
    (lambda: SceneSpec(physics_dt=0.0), "scene.physics_dt"),
    (lambda: TargetSpec(width=-1.0), "target.width"),
    (lambda: TargetSpec(width=0.1, height=0.1), "square"),
    (lambda: TargetSpec(center=[0, 1]), "target.center"),
    (lambda: CameraMount(fovy_deg=190.0), "camera.fovy_deg"),
    (lambda: CameraMount(offset=[0, 0, "x"]), "camera.offset"),
])
def test_config_errors(build, message):
    with pytest.raises(ConfigError, match=message):
        build()
