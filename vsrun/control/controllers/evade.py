"""``evade``: the avoidability reference. No visual task: the arm only moves away from the obstacles, as
fast as the joint speed and position limits allow, without touching the environment
(:class:`~vsrun.control.programs.EscapeProgram`). Without an obstacle within reach the arm holds still; if
even the escape is infeasible, the arm stops."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.programs import EscapeProgram
from vsrun.control.state import StepState


@register
class EvadeController(Controller):
    name = "evade"
    solves_qp = True
    repulsion = False
    needs_features = False  # the target may leave the view: the episode goes on until the pass is over

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.program = EscapeProgram(params, ctx)

    def reset(self) -> None:
        self.program.rate.reset()

    def compute(self, state: StepState) -> ControlOutput:
        it = state.interaction
        qd, active, ok = self.program.solve(state)
        return ControlOutput(qd=qd, nu1=it.nu1_max, nu2=it.nu2, visual_task_active=False,
                             active_barriers=active, infeasible=not ok)
