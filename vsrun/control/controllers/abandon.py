"""``abandon``: drop the visual task while ν2 exceeds a threshold and only repel (eqs. 21–22)."""

from __future__ import annotations

import numpy as np

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.laws import TaskLaw, Tasks
from vsrun.control.state import StepState


@register
class AbandonController(Controller):
    name = "abandon"

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.tasks = Tasks.of(params, ctx)
        self.law = TaskLaw(self.tasks, params.pinv)
        self.reset()

    def reset(self) -> None:
        self._abandoned = False

    def compute(self, state: StepState) -> ControlOutput:
        it = state.interaction
        threshold = self.params.abandon_threshold
        # Hysteresis (drop above the threshold, re-acquire below half of it) avoids chattering.
        self._abandoned = it.nu2 > (0.5 * threshold if self._abandoned else threshold)
        if self._abandoned:  # no visual task: nothing to protect but the limits
            out = self.output(state, visual_task_active=False)
            np.add(self.tasks.repulsion.command(state), self.tasks.joint_limits.command(state), out=out.qd)
            return out
        out = self.output(state)
        self.law.solve(state, out.qd)
        return out
