"""``additive``: eq. (27) plus the repulsion of eqs. (21)–(22), without any task relaxation."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.state import StepState


@register
class AdditiveController(Controller):
    name = "additive"

    def compute(self, state: StepState) -> ControlOutput:
        it = state.interaction
        qd = self.full_task(state, self.full_command(state)) + self.joint_repulsion(state)
        q_sec = self.secondary(state, self.joint_limit_term(state))
        if q_sec is not None:
            qd = qd + q_sec
        return ControlOutput(qd=qd, nu1=float(it.nu1.max(initial=0.0)), nu2=it.nu2, visual_task_active=True)
