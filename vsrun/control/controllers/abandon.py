"""``abandon``: drop the visual task while ν2 exceeds a threshold and only repel (eqs. 21–22)."""

from __future__ import annotations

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
        nu1 = float(it.nu1.max(initial=0.0))
        if self._abandoned:  # no visual task: nothing to protect but the limits
            return ControlOutput(qd=self.joint_repulsion(state) + q_jl, nu1=nu1, nu2=it.nu2, visual_task_active=False)
        qd = self.full_task(state, self.full_command(state))
        q_sec = self.secondary(state, q_jl)
        if q_sec is not None:
            qd = qd + q_sec
        return ControlOutput(qd=qd, nu1=nu1, nu2=it.nu2, visual_task_active=True)
