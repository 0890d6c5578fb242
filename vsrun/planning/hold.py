"""The simplest planner: hold the desired kept features at their values when the interaction starts.

Section III.D: "the desired trajectory for the centroid and the variance features can be intact or may
be set as these value at the last capture of the visual servoing task".
"""

from __future__ import annotations

import numpy as np

from vsrun.planning.base import PlanningContext, PlanResult

__all__ = ["HoldPlanner"]


class HoldPlanner:
    name = "hold"

    def __init__(self) -> None:
        self._held: np.ndarray | None = None
        self._zero: np.ndarray | None = None

    def reset(self, s1_des: np.ndarray) -> None:
        self._held = np.array(s1_des, dtype=float)
        self._zero = np.zeros_like(self._held)

    def update(self, ctx: PlanningContext) -> PlanResult:
        if self._held is None:
            self.reset(ctx.s1_des)
        return PlanResult(s1_des=self._held, s1_des_dot=self._zero)
