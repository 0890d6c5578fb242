"""Preallocated per-step buffers of one episode, filled by the episode loop, read by every writer.

The loop writes row ``k`` in place (no per-step allocation); writers (Parquet, Rerun, figures) take the
filled prefix with :meth:`Timeseries.trimmed`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["SceneInfo", "Timeseries"]


@dataclass(slots=True)
class SceneInfo:
    """Static facts about an episode's scene, for drawing."""

    target_corners_world: np.ndarray  # (N, 3)
    obstacle_radii: np.ndarray  # (M,)
    capsule_radii: np.ndarray  # (K,) robot link capsules
    capsule_names: list[str]
    image_width: int
    image_height: int
    fx: float
    fy: float
    cx: float
    cy: float
    feature_names: list[str]
    kept_names: list[str]
    rho1: float
    rho2: float
    # the bounded environment boxes of the scene (the table; the floor is unbounded): world centre, half
    # sizes and orientation (quaternion x, y, z, w)
    box_names: list[str] = field(default_factory=list)
    box_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    box_half_sizes: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    box_quaternions: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    # the desired view (normalised image points (N, 2)) and the desired camera pose (4, 4), for drawing
    desired_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    desired_camera_pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    solves_qp: bool = False  # the controller solves a barrier QP (its plot of active rows, slack, infeasibility)


@dataclass(slots=True)
class Timeseries:
    """Everything logged per control step (T rows)."""

    t: np.ndarray  # (T,) s
    q: np.ndarray  # (T, nq)
    qd: np.ndarray  # (T, nq) commanded joint velocity
    s: np.ndarray  # (T, n) features
    s_des: np.ndarray  # (T, n) desired features (kept part may come from the planner)
    feature_error: np.ndarray  # (T,) ||s - s_des|| of the full task
    nu1: np.ndarray  # (T,) repulsion activation, eq. (20)
    nu2: np.ndarray  # (T,) task relaxation, eq. (20)
    distance: np.ndarray  # (T,) m, min surface distance robot-obstacles, true geometry (inf when none)
    sensed_distance: np.ndarray  # (T,) m, the same as the controller sees it (the sensed obstacles)
    control_link: np.ndarray  # (T,) int, link carrying the closest point (-1 when none), true geometry
    control_point: np.ndarray  # (T, 3) closest point P, true geometry
    image_points: np.ndarray  # (T, N, 2) normalised image coordinates of the target corners
    fov_margin_px: np.ndarray  # (T,)
    camera_pose: np.ndarray  # (T, 4, 4) world pose of the camera (x right, y down, z optical axis)
    obstacle_pos: np.ndarray  # (T, M, 3) true centres (capsules: the axis point closest to the robot)
    obstacle_axes: np.ndarray  # (T, M, 2, 3) true obstacle axes (a sphere: both ends at its centre)
    sensed_axes: np.ndarray  # (T, S, 2, 3) the obstacles as the controller sees them (the sensor's estimate)
    sensed_std: np.ndarray  # (T,) m, the estimate's standard deviation per coordinate (0: the oracle)
    capsules: np.ndarray  # (T, K, 2, 3) world end points of the robot's link capsules
    active_barriers: np.ndarray  # (T,) int, barrier rows active at the QP solution (0 without a QP)
    max_slack: np.ndarray  # (T,) largest soft-barrier slack (FOV, px)
    qp_infeasible: np.ndarray  # (T,) bool, the QP had no solution: the step fell back to `evade`
    n: int = field(default=0)  # rows filled

    @classmethod
    def allocate(cls, steps: int, nq: int, n_features: int, n_points: int, n_obstacles: int,
                 n_capsules: int, n_sensed: int | None = None) -> Timeseries:
        """Zeroed rows for ``steps``; ``n_sensed`` obstacles as the controller sees them (default: the
        ``n_obstacles`` true ones)."""
        n_sensed = n_obstacles if n_sensed is None else n_sensed
        z = np.zeros
        return cls(
            t=z(steps), q=z((steps, nq)), qd=z((steps, nq)), s=z((steps, n_features)),
            s_des=z((steps, n_features)), feature_error=z(steps), nu1=z(steps), nu2=z(steps),
            distance=np.full(steps, np.inf), sensed_distance=np.full(steps, np.inf),
            control_link=np.full(steps, -1, dtype=np.int64),
            control_point=z((steps, 3)), image_points=z((steps, n_points, 2)), fov_margin_px=z(steps),
            camera_pose=z((steps, 4, 4)), obstacle_pos=z((steps, n_obstacles, 3)),
            obstacle_axes=z((steps, n_obstacles, 2, 3)), sensed_axes=z((steps, n_sensed, 2, 3)), sensed_std=z(steps),
            capsules=z((steps, n_capsules, 2, 3)), active_barriers=np.zeros(steps, dtype=np.int64),
            max_slack=z(steps), qp_infeasible=np.zeros(steps, dtype=bool),
        )

    def trimmed(self) -> Timeseries:
        """A view of the filled rows only."""
        arrays = {f.name: getattr(self, f.name)[: self.n] for f in fields(self) if f.name != "n"}
        return Timeseries(**arrays, n=self.n)
