"""``paper``: eq. (24), the published safe-interaction law, by the blended solver."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.laws import BlendedLaw, Tasks
from vsrun.control.state import StepState


@register
class PaperController(Controller):
    """Eq. (24) (:class:`~vsrun.control.laws.BlendedLaw`)."""

    name = "paper"
    uses_planner = True

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.law = BlendedLaw(Tasks.of(params, ctx), params.pinv)

    def compute(self, state: StepState) -> ControlOutput:
        out = self.output(state)
        self.law.solve(state, out.qd)
        return out
