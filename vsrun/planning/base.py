"""The planner interface: what sets the desired kept features s_des-1 during interaction (section III.D).

The controller calls ``planner.update(ctx)`` once per control step and uses the returned desired value
and its rate (the feed-forward term ṡ_des-1 of eq. 25). A planner never reads MuJoCo data: everything it
may use is in :class:`PlanningContext`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["PlanningContext", "PlanResult", "Planner"]


@dataclass(slots=True)
class PlanningContext:
    """Scene and task state at one control step (world frame, SI units; arrays are read-only views)."""

    t: float  # s
    dt: float  # control period, s
    nu2: float  # task relaxation, eq. (20) with nu2's parameters
    s1: np.ndarray  # (k,) current kept features (centroid and variance part)
    s1_des: np.ndarray  # (k,) desired kept features held by the controller now
    variance_index: tuple[int, ...]  # indices into s1 of the variance feature(s)
    distance: float  # m, surface distance robot-obstacle of the governing obstacle
    P: np.ndarray  # (3,) closest point on the robot (control point)
    O: np.ndarray  # (3,) obstacle centre
    D: np.ndarray  # (3,) unit vector from the obstacle towards P (repulsion direction, eq. 21)
    obstacle_velocity: np.ndarray  # (3,) m/s
    link: int  # index of the exposed link (1..nq arm links, nq + 1 = camera body, 0 = base)
    link_direction: np.ndarray  # (3,) unit vector along the exposed link (towards the tip)
    joint_axis: np.ndarray  # (3,) unit axis of the joint that moves the exposed link
    q: np.ndarray  # (nq,)
    camera_depth: float  # m, depth of the target centroid in the camera frame
    fov_margin_px: float  # smallest distance of a target point to the image border
    L1J: np.ndarray  # (k, nq) kept task Jacobian  L̂1 J
    J_P: np.ndarray  # (3, nq) translational Jacobian of P (eq. 22)


@dataclass(slots=True)
class PlanResult:
    s1_des: np.ndarray  # (k,) desired kept features to use at this step
    s1_des_dot: np.ndarray  # (k,) their rate, the feed-forward of eq. (25)


class Planner(Protocol):
    """Sets the desired kept features; ``reset`` is called when an interaction starts."""

    name: str

    def reset(self, s1_des: np.ndarray) -> None: ...

    def update(self, ctx: PlanningContext) -> PlanResult: ...
