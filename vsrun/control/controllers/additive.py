"""``additive``: eq. (27) plus the repulsion of eqs. (21)–(22), without any task relaxation."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.laws import TaskLaw, Tasks
from vsrun.control.state import StepState


@register
class AdditiveController(Controller):
    name = "additive"

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.law = TaskLaw(Tasks.of(params, ctx), params.pinv)

    def compute(self, state: StepState) -> ControlOutput:
        out = self.output(state)
        self.law.solve(state, out.qd, repulsion=True)
        return out
