"""``paper``: eq. (24), the published safe-interaction law, by the blended solver."""

from __future__ import annotations

from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.params import NEGLIGIBLE_NU
from vsrun.control.solvers.blended import blended_eq24
from vsrun.control.state import StepState


@register
class PaperController(Controller):
    """Eq. (24): the full task fades with ν2 into the kept task plus the repulsion in its null space.

    With ``posture_gain`` or ``joint_limit_gain`` set, a lowest-priority term acts in the null space of the
    full task (faded out with ν2); during interaction the joint-limit avoidance shares the kept task's null
    space with q̇_rep.
    """

    name = "paper"
    uses_planner = True

    def blended(self, state: StepState) -> ControlOutput:
        nu2 = state.interaction.nu2
        q_jl = self.joint_limit_term(state)
        out = self.output(state)
        if nu2 >= NEGLIGIBLE_NU:  # below, the kept-task term (weight ν2) is rounding level: skipped
            full_qd = self.full_task(state, self.full_command(state), out=self._full_qd)
            blended_eq24(full_qd, state.L1_hat, state.J, self.kept_command(state), self.joint_repulsion(state) + q_jl,
                         nu2, self.params.pinv, out=out.qd)
        else:  # (1 − ν2) (L̂J)⁺ ṡ_com, the weight applied as the solution is written
            self.full_task(state, self.full_command(state), out=out.qd, scale=1.0 - nu2)
        q_sec = self.secondary(state, q_jl)
        if q_sec is not None:
            out.qd += (1.0 - nu2) * q_sec
        return out

    def compute(self, state: StepState) -> ControlOutput:
        return self.blended(state)
