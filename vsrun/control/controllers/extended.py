"""``extended``: vsrun's extension of eq. (24) (anticipation, pivot repulsion, posture and joint-limit terms),
passed through a barrier filter: the command closest to the extended law's that keeps the hard obstacle
and environment barriers and the joint bounds, with the FOV soft (``qp``'s constraints and feasibility
policy: an infeasible step relaxes the obstacle dampers by the least common rate, never the table:
:class:`~vsrun.control.programs.RelaxedFallback`):

    min ‖q̇ − q̇_law‖² + w_f σ²   s.t. the barriers of :class:`~vsrun.control.programs.BarrierProgram`.

Where no barrier is active the command is the extended law's, unchanged.
"""

from __future__ import annotations

import numpy as np

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.laws import BlendedLaw, Tasks
from vsrun.control.programs import BarrierProgram, RelaxedFallback
from vsrun.control.state import StepState
from vsrun.robot.limits import scale_to_speed_limits


@register
class ExtendedController(Controller):
    name = "extended"
    solves_qp = True
    uses_planner = True

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.law = BlendedLaw(Tasks.of(params, ctx), params.pinv)
        self.program = BarrierProgram(params, ctx, fallback=RelaxedFallback(params, ctx))
        nq = self.program.nq
        self.program.qp.H[:nq, :nq] = np.eye(nq)

    def reset(self) -> None:
        self.program.rate.reset()

    def compute(self, state: StepState) -> ControlOutput:
        law = self.output(state)
        self.law.solve(state, law.qd)
        program = self.program
        # the law's command as the velocity interface would apply it (uniform speed scaling), then filtered
        np.negative(scale_to_speed_limits(law.qd, self.ctx.qd_max), out=program.qp.f[: program.nq])
        out = program.solve(state)
        out.nu1 = law.nu1
        return out
