"""``abandon``: drop the visual task while ν2 exceeds a threshold and only repel (eqs. 21–22)."""

from __future__ import annotations

import numpy as np

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.state import StepState


@register
class AbandonController(Controller):
    name = "abandon"

    def reset(self) -> None:
        self._abandoned = False

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.reset()

    def compute(self, state: StepState) -> ControlOutput:
        it = state.interaction
        threshold = self.params.abandon_threshold
        # Hysteresis (drop above the threshold, re-acquire below half of it) avoids chattering.
        self._abandoned = it.nu2 > (0.5 * threshold if self._abandoned else threshold)
        q_jl = self.joint_limit_term(state)
        if self._abandoned:  # no visual task: nothing to protect but the limits
            out = self.output(state, visual_task_active=False)
            np.add(self.joint_repulsion(state), q_jl, out=out.qd)
            return out
        out = self.output(state)
        self.full_task(state, self.full_command(state), out=out.qd)
        q_sec = self.secondary(state, q_jl)
        if q_sec is not None:
            out.qd += q_sec
        return out
