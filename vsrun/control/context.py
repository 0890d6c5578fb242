"""What a controller, its tasks and its barriers know of their episode besides the per-step state."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from vsrun.safety.environment import Box
from vsrun.vision.camera import PinholeCamera

__all__ = ["ControllerContext"]


@dataclass(frozen=True, slots=True)
class ControllerContext:
    """The episode's sizes, limits and scene, fixed for its duration (buffers are sized from them)."""

    n_features: int
    n_kept: int
    partitioned: bool  # the kept features are the first rows of the full vector (sets s, s_prime)
    q_posture: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    dt: float
    camera: PinholeCamera
    boxes: list[Box] = field(default_factory=list)  # the environment (table, floor)
    n_obstacles: int = 0
    n_capsules: int = 0
    n_points: int = 0  # target corners in the image
    obstacle_radii: tuple[float, ...] = ()  # m, per obstacle (spheres, then three capsules per arm)
    capsule_obstacles: bool = False  # every obstacle an axis (StepState.segments), the spheres as points

    @property
    def nq(self) -> int:
        return self.q_min.shape[0]
