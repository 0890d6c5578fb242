"""``additive``: eq. (27) plus the repulsion of eqs. (21)–(22), without any task relaxation."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.state import StepState


@register
class AdditiveController(Controller):
    name = "additive"

    def compute(self, state: StepState) -> ControlOutput:
        out = self.output(state)
        self.full_task(state, self.full_command(state), out=out.qd)
        out.qd += self.joint_repulsion(state)
        q_sec = self.secondary(state, self.joint_limit_term(state))
        if q_sec is not None:
            out.qd += q_sec
        return out
