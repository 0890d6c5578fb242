"""What a control step returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControlOutput"]


@dataclass(slots=True)
class ControlOutput:
    """A step's command. The controllers of eq. (24) and its baselines return one buffer, refilled by every
    ``compute`` (no per-step allocation): read it, or copy it, before the next step."""

    qd: np.ndarray  # (nq,) command before the robot's limits
    nu1: float  # largest repulsion activation over the obstacles
    nu2: float  # task relaxation (governed by the closest obstacle)
    visual_task_active: bool  # False while `abandon` or `evade` has dropped the task
    active_barriers: int = 0  # barrier rows active at the solution (QP controllers)
    max_slack: float = 0.0  # largest slack of a soft barrier (px for the FOV)
    infeasible: bool = False  # the QP had no solution: the step fell back to its fallback policy
