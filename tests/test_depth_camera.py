"""The depth camera's rays cast in the MuJoCo world (vsrun.sim.depth_camera)."""

from __future__ import annotations

import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform, before MuJoCo renders)
from vsrun.app.config import compose_config, episode_spec
from vsrun.sensing.depth import depth_geometry
from vsrun.sensing.params import SensingParams
from vsrun.sim.depth_camera import DepthCamera, render_depth
from vsrun.sim.world import World


def _world_and_camera(width=80, height=60):
    spec = episode_spec(compose_config("case1", []))
    world = World(spec.scene)
    world.reset(np.asarray(spec.q_init))
    g = depth_geometry(SensingParams(kind="depth", width=width, height=height))
    return world, g, DepthCamera(world.model, world.data, g, 10.0)


def test_ray_cast_depth_agrees_with_the_renderers_depth_buffer():
    world, g, camera = _world_and_camera()
    rays = camera.depth(np.arange(g.n_pixels)).reshape(g.height, g.width)
    image, renderer = render_depth(world.model, world.data, g)
    renderer.close()
    both = np.isfinite(rays) & (rays < 6.0)
    # the buffer's depth quantisation and the edges of geoms aside, the same surfaces at the same depths
    assert np.median(np.abs(image[both] - rays[both])) < 2e-3
    assert np.mean(np.abs(image[both] - rays[both]) < 0.01) > 0.97
    world.close()


def test_the_static_depth_leaves_out_the_robot_and_a_frame_is_the_whole_scenes():
    import mujoco

    world, g, camera = _world_and_camera()
    pixels = np.arange(g.n_pixels)
    geom, dist = np.empty(g.n_pixels, dtype=np.int32), np.empty(g.n_pixels)
    mujoco.mj_multiRay(world.model, world.data, g.origin, g.directions.ravel(), None, 1, -1, geom, dist, None,
                       g.n_pixels, 10.0)
    whole = np.where(geom >= 0, dist, np.inf) * g.axial  # every geom in one cast
    np.testing.assert_allclose(camera.depth(pixels), whole, rtol=0, atol=1e-9)
    robot = np.isin(geom, [world.model.geom(f"link{i}").id for i in range(1, 8)])
    assert robot.sum() > 50
    assert (camera.static_depth()[robot] > whole[robot] + 1e-3).all()  # behind the arm: the table, the floor
    world.close()
