"""The two public MuJoCo ways to the depth camera's image, timed (CPU time per frame): ``mujoco.Renderer``'s
depth buffer (update_scene + render) and ``mj_multiRay`` over every pixel, over the moving geoms only (the
static scene cast once, as vsrun.sim.depth_camera does), and over the region of interest of a frame of case 1.

    MUJOCO_GL=egl .venv/bin/python experiments/depth_render_cost.py
"""

from __future__ import annotations

import time

import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform)
from vsrun.app.config import compose_config, episode_spec
from vsrun.episode.loop import Episode
from vsrun.sim.depth_camera import render_depth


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
    every = np.arange(sensor.geometry.n_pixels)
    rays = cpu_ms(lambda: sensor.camera.depth(every))
    roi, _ = sensor.read(run.state.ends)
    rays_roi = cpu_ms(lambda: sensor.camera.depth(roi))
    frame = cpu_ms(lambda: sensor.measure(0.0, run.state.ends))
    renderer.close()
    episode.close()
    return (f"{width}x{height}: Renderer depth {render:.2f} ms, mj_multiRay all pixels {rays:.2f} ms, "
            f"region of interest ({roi.size} px) {rays_roi:.2f} ms; a whole frame of the pipeline {frame:.2f} ms")


if __name__ == "__main__":
    for size in ((80, 60), (160, 120), (320, 240)):
        print(measure(*size))
