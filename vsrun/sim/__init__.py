"""vsrun.sim: the MuJoCo world (scene built with MjSpec, waypoint obstacles, stepping and rendering)."""

from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import CameraMount, SceneSpec, TargetSpec, build_scene, target_corners
from vsrun.sim.world import World, time_bare_step

__all__ = [
    "ObstacleSpec",
    "TargetSpec",
    "CameraMount",
    "SceneSpec",
    "build_scene",
    "target_corners",
    "World",
    "time_bare_step",
]
