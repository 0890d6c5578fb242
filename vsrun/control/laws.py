"""The laws the controllers compose from the tasks of :mod:`vsrun.control.tasks` and a pseudo-inverse
solver: the classical law of eq. (27) on the full feature task, the blended eq. (24), and the
lowest-priority posture and joint-limit terms in the null space of the full task."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun.control.context import ControllerContext
from vsrun.control.params import NEGLIGIBLE_NU, ControllerParams
from vsrun.control.pinv import DampedPinv
from vsrun.control.solvers.blended import blended_eq24
from vsrun.control.state import StepState
from vsrun.control.tasks import FeatureTask, JointLimitPush, PostureTask, Repulsion

__all__ = ["Tasks", "TaskLaw", "BlendedLaw"]


@dataclass(frozen=True, slots=True)
class Tasks:
    """The tasks and velocity terms of one controller, with their buffers."""

    full: FeatureTask
    kept: FeatureTask
    posture: PostureTask
    joint_limits: JointLimitPush
    repulsion: Repulsion

    @classmethod
    def of(cls, params: ControllerParams, ctx: ControllerContext, kept_weight: float = 1.0,
           posture_weight: float = 1.0) -> Tasks:
        g = params.gains
        # eq. (25): γ1 on the kept rows of the full vector when partitioned, γ2 elsewhere
        gamma_full = np.full(ctx.n_features, g.gamma2)
        if ctx.partitioned:
            gamma_full[: ctx.n_kept] = g.gamma1
        return cls(full=FeatureTask(gamma_full, kept=False),
                   kept=FeatureTask(np.full(ctx.n_kept, g.gamma1), kept=True, weight=kept_weight),
                   posture=PostureTask(ctx.q_posture, params.posture_gain, weight=posture_weight),
                   joint_limits=JointLimitPush(ctx.q_min, ctx.q_max, params.joint_limit_gain,
                                               params.joint_limit_band),
                   repulsion=Repulsion(params.repulsion, ctx.nq))


class TaskLaw:
    """Eq. (27), q̇ = (L̂J)⁺ ṡ_com, on the full feature task, and the lowest-priority terms in its null space."""

    def __init__(self, tasks: Tasks, pinv: DampedPinv) -> None:
        self.tasks, self.pinv = tasks, pinv

    def full(self, state: StepState, out: np.ndarray | None = None, scale: float = 1.0,
             b: np.ndarray | None = None) -> np.ndarray:
        """(L̂J)⁺ b (eq. 27 for the task's own b = ṡ_com), times ``scale``, into ``out`` if given."""
        task = self.tasks.full
        return self.pinv.solve_task(task.interaction(state), state.J, task.command(state) if b is None else b,
                                    out=out, scale=scale)

    def secondary(self, state: StepState, q_jl: np.ndarray) -> np.ndarray | None:
        """Lowest priority, in the null space of the full visual task: the posture pull and the joint-limit
        push ``q_jl``; None when neither is configured (the paper's law has no such term)."""
        posture = self.tasks.posture
        if not (posture.active or self.tasks.joint_limits.active):
            return None
        q_sec = q_jl.copy()
        if posture.active:
            q_sec += posture.command(state)
        if not q_sec.any():
            return None
        L = self.tasks.full.interaction(state)
        q_sec -= self.full(state, b=L @ (state.J @ q_sec))
        return q_sec

    def solve(self, state: StepState, out: np.ndarray, repulsion: bool = False) -> np.ndarray:
        """Eq. (27) into ``out`` (plus the repulsion of eqs. 21–22 with ``repulsion``), then the lowest-priority
        terms."""
        self.full(state, out=out)
        if repulsion:
            out += self.tasks.repulsion.command(state)
        q_sec = self.secondary(state, self.tasks.joint_limits.command(state))
        if q_sec is not None:
            out += q_sec
        return out


class BlendedLaw:
    """Eq. (24): the full task fades with ν2 into the kept task plus the repulsion in its null space.

    With ``posture_gain`` or ``joint_limit_gain`` set, a lowest-priority term acts in the null space of the
    full task (faded out with ν2); during interaction the joint-limit avoidance shares the kept task's null
    space with q̇_rep.
    """

    def __init__(self, tasks: Tasks, pinv: DampedPinv) -> None:
        self.tasks, self.pinv, self.law = tasks, pinv, TaskLaw(tasks, pinv)
        self._full_qd = np.empty(tasks.posture.q_posture.shape[0])

    def solve(self, state: StepState, out: np.ndarray) -> np.ndarray:
        nu2 = state.interaction.nu2
        tasks, law = self.tasks, self.law
        q_jl = tasks.joint_limits.command(state)
        if nu2 >= NEGLIGIBLE_NU:  # below, the kept-task term (weight ν2) is rounding level: skipped
            full_qd = law.full(state, out=self._full_qd)
            blended_eq24(full_qd, tasks.kept.interaction(state), state.J, tasks.kept.command(state),
                         tasks.repulsion.command(state) + q_jl, nu2, self.pinv, out=out)
        else:  # (1 − ν2) (L̂J)⁺ ṡ_com, the weight applied as the solution is written
            law.full(state, out=out, scale=1.0 - nu2)
        q_sec = law.secondary(state, q_jl)
        if q_sec is not None:
            out += (1.0 - nu2) * q_sec
        return out
