"""``ibvs``: the classical law of eq. (27), blind to obstacles (the baseline of the case studies)."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.state import StepState


@register
class IbvsController(Controller):
    name = "ibvs"
    repulsion = False

    def compute(self, state: StepState) -> ControlOutput:
        out = self.output(state)
        self.full_task(state, self.full_command(state), out=out.qd)
        q_sec = self.secondary(state, self.joint_limit_term(state))
        if q_sec is not None:
            out.qd += q_sec
        return out
