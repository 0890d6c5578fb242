"""The two public MuJoCo ways to the depth camera's image, timed (CPU time per frame): ``mujoco.Renderer``'s
depth buffer (update_scene + render) and ``mj_multiRay`` over every pixel and the moving geoms (the static
scene cast once); then vsrun.sim.depth_camera's frame, which casts only the rays that pass within reach of a
moving geom, over every pixel and over the region of interest of a frame of case 1 (with the rays it cast).

    MUJOCO_GL=egl .venv/bin/python experiments/depth_render_cost.py
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform)
from vsrun.app.config import compose_config, episode_spec
from vsrun.episode.loop import Episode
from vsrun.sim.depth_camera import render_depth
from vsrun.sim.scene import MOVING_GROUP


def cpu_ms(fn, n: int = 40) -> float:
    fn()
    t0 = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t0) / n * 1e3


def measure(width: int, height: int) -> str:
    spec = episode_spec(compose_config("case1", ["sensing=depth", f"sensing.width={width}",
                                                 f"sensing.height={height}"]))
    episode = Episode(spec)
    run = episode.start()
    sensor, world = run.obstacle_sensor, episode.world
    episode.robot.update(episode.q_init, run.state.J, run.state.ends)
    _, renderer = render_depth(world.model, world.data, sensor.geometry)
    render = cpu_ms(lambda: render_depth(world.model, world.data, sensor.geometry, renderer))
    g, camera = sensor.geometry, sensor.camera
    every = np.arange(g.n_pixels)
    geom, dist = np.empty(g.n_pixels, dtype=np.int32), np.empty(g.n_pixels)
    moving = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    moving[MOVING_GROUP] = 1
    rays = cpu_ms(lambda: mujoco.mj_multiRay(world.model, world.data, g.origin, g.directions.ravel(), moving, 0, -1,
                                             geom, dist, None, g.n_pixels, camera.cutoff))
    culled = cpu_ms(lambda: camera.depth(every))
    culled_rays = camera.rays_cast
    roi, _ = sensor.read(run.state.ends)
    rays_roi = cpu_ms(lambda: camera.depth(roi))
    frame = cpu_ms(lambda: sensor.measure(0.0, run.state.ends))
    renderer.close()
    episode.close()
    return (f"{width}x{height}: Renderer depth {render:.2f} ms, mj_multiRay all pixels {rays:.2f} ms; the frame's "
            f"cast: all pixels {culled:.2f} ms ({culled_rays} rays cast), region of interest ({roi.size} px) "
            f"{rays_roi:.2f} ms ({camera.rays_cast} rays cast); a whole frame of the pipeline {frame:.2f} ms")


if __name__ == "__main__":
    for size in ((80, 60), (160, 120), (320, 240)):
        print(measure(*size))
