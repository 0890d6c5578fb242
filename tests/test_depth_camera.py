"""The depth camera's rays cast in the MuJoCo world (vsrun.sim.depth_camera)."""

from __future__ import annotations

import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform, before MuJoCo renders)
from vsrun.app.config import compose_config, episode_spec
from vsrun.sensing.depth import depth_geometry
from vsrun.sensing.params import SensingParams
from vsrun.sim.depth_camera import DepthCamera, rays_near_geoms, rays_near_geoms_numpy, render_depth
from vsrun.sim.obstacles import HumanArmSpec, ObstacleSpec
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


def test_a_frame_casts_only_the_rays_near_a_moving_geom_and_gives_every_pixel_to_the_bit():
    """A sphere and a reaching arm in front of the robot: the frame's depth equals the moving geoms cast at every
    pixel (then the nearer of that and the static depth), bit for bit, from far fewer rays."""
    import dataclasses

    import mujoco

    spec = episode_spec(compose_config("case1", []))
    arm = HumanArmSpec(shoulder=[0.5, -0.6, 0.9], rest=[0.5, -0.45, 0.45], goal=[0.5, -0.15, 0.65], t_start=0.0)
    scene = dataclasses.replace(spec.scene, obstacles=[ObstacleSpec(0.06, [[0.0, 0.45, -0.25, 0.75]])], arms=[arm])
    world = World(scene)
    world.reset(np.asarray(spec.q_init))
    g = depth_geometry(SensingParams(kind="depth", width=80, height=60))
    camera = DepthCamera(world.model, world.data, g, 10.0)
    pixels = np.arange(g.n_pixels)
    moving = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    moving[1] = 1
    geom, dist = np.empty(g.n_pixels, dtype=np.int32), np.empty(g.n_pixels)
    mujoco.mj_multiRay(world.model, world.data, g.origin, g.directions.ravel(), moving, 0, -1, geom, dist, None,
                       g.n_pixels, 10.0)
    every = np.minimum(np.where(geom >= 0, dist, np.inf) * g.axial, camera.static_depth())
    assert np.array_equal(camera.depth(pixels), every)
    np.testing.assert_array_equal(camera.geoms(pixels), geom)
    hit = set(geom[geom >= 0].tolist())
    for name in ("obstacle0", "arm0_upper_arm", "link4"):  # each in view
        assert world.model.geom(name).id in hit, name
    assert (geom >= 0).sum() <= camera.rays_cast < 0.5 * g.n_pixels
    world.close()


def test_the_ray_culling_kernel_equals_its_reference_on_spheres_and_capsules():
    """Random rays against random capsules and spheres (axes of zero length): the same rays, every one of
    them within reach by a dense sampling of its segment, every other one farther."""
    rng = np.random.default_rng(8)
    for _ in range(40):
        directions = rng.normal(size=(500, 3))
        directions[:, 2] = 2.0 + 3.0 * np.abs(directions[:, 2])
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        pixels = np.sort(rng.choice(500, size=300, replace=False)).astype(np.int64)
        origin = rng.normal(size=3)
        G = int(rng.integers(1, 8))
        centre = origin + [0.0, 0.0, 2.5] + 0.6 * rng.normal(size=(G, 3))
        axis = 0.2 * rng.normal(size=(G, 3)) * (rng.random((G, 1)) < 0.7)
        ends = np.ascontiguousarray(np.stack([centre - axis, centre + axis], axis=1))
        radii = rng.uniform(0.02, 0.2, G)
        got, want = np.empty(300, dtype=np.int64), np.empty(300, dtype=np.int64)
        n = rays_near_geoms(origin, directions, pixels, ends, radii, got)
        assert n == rays_near_geoms_numpy(origin, directions, pixels, ends, radii, want)
        np.testing.assert_array_equal(got[:n], want[:n])
        s = np.linspace(0.0, 1.0, 401)
        points = ends[:, None, 0] + s[None, :, None] * (ends[:, None, 1] - ends[:, None, 0]) - origin  # (G, S, 3)
        u = directions[pixels]
        along = np.maximum(np.einsum("nj,gsj->ngs", u, points), 0.0)
        gap = np.linalg.norm(points[None] - along[..., None] * u[:, None, None], axis=3).min(axis=2)  # (n, G)
        near = (gap <= radii).any(axis=1)
        chosen = np.zeros(300, dtype=bool)
        chosen[got[:n]] = True
        assert chosen[near].all()  # the sampling finds no ray within reach that the kernel left out
        assert not chosen[(gap > radii + 1e-3).all(axis=1)].any()  # nor keeps one that is clearly farther
