"""The controller interface and what every controller shares: the proximities of eq. (20) computed once
per step (:meth:`Controller.prepare`), the repulsion of eqs. (21)–(22), the full-task solve of eq. (27)
and the lowest-priority posture and joint-limit terms."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from vsrun.control.context import ControllerContext
from vsrun.control.params import ControllerParams, negligible_beyond
from vsrun.control.state import Interaction, StepState
from vsrun.control.tasks import feature_command, joint_limit_velocity, posture_velocity
from vsrun.safety.proximity import proximities
from vsrun.safety.repulsion import joint_repulsion, repulsive_velocity

__all__ = ["ControllerContext", "ControlOutput", "Controller", "make_controller"]


@dataclass(slots=True)
class ControlOutput:
    """A step's command. The controllers of eq. (24) and its baselines return one buffer, refilled by every
    ``compute`` (no per-step allocation): read it, or copy it, before the next step."""

    qd: np.ndarray  # (nq,) command before the robot's limits
    nu1: float  # largest repulsion activation over the obstacles
    nu2: float  # task relaxation (governed by the closest obstacle)
    visual_task_active: bool  # False while `abandon` or `evade` has dropped the task
    active_barriers: int = 0  # barrier rows active at the solution (QP controllers)
    max_slack: float = 0.0  # largest slack of a soft barrier (px for the FOV)
    infeasible: bool = False  # the QP had no solution: the step fell back to `evade`


class Controller(ABC):
    """Maps a :class:`StepState` to a joint-velocity command. Subclasses set ``name`` and register."""

    name: ClassVar[str]
    uses_planner: ClassVar[bool] = False  # the desired kept features come from the planner while relaxed
    repulsion: ClassVar[bool] = True  # eqs. (21)–(22) are part of the law
    needs_features: ClassVar[bool] = True  # losing the target ends the episode (not for `evade`)

    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None:
        self.params = params
        self.ctx = ctx
        g = params.gains
        # eq. (25): γ1 on the kept rows of the full vector when partitioned, γ2 elsewhere
        self.gamma_full = np.full(ctx.n_features, g.gamma2)
        if ctx.partitioned:
            self.gamma_full[: ctx.n_kept] = g.gamma1
        self.gamma_kept = np.full(ctx.n_kept, g.gamma1)  # γ1 per kept row: the compiled command takes a vector
        nq = ctx.q_min.shape[0]
        # The step's buffers, allocated once: the commands of eq. (25), the full-task solution, the
        # repulsion, the output; and the joint-limit term when it is off (read-only: it is shared).
        self._b, self._b1 = np.empty(ctx.n_features), np.empty(ctx.n_kept)
        self._full_qd, self._q_rep = np.empty(nq), np.empty(nq)
        self._no_push = np.zeros(nq)
        self._no_push.flags.writeable = False
        self._out = ControlOutput(qd=np.zeros(nq), nu1=0.0, nu2=0.0, visual_task_active=True)
        # Beyond this effective distance ν1 < NEGLIGIBLE_NU: the obstacle's repulsion (and its J_P) is skipped.
        self._repulsion_reach = negligible_beyond(params.nu1) if self.repulsion else -np.inf

    def reset(self) -> None:  # noqa: B027 - an optional hook: most controllers keep no state
        """Forget the state of a previous episode."""

    # ------------------------------------------------------------------ proximities, once per step
    def effective_distances(self, state: StepState) -> np.ndarray:
        """The distances that ν sees: shortened by how far each obstacle closes in over ``anticipation_s``.

        The paper notes (section III.C) that the obstacle's direction and speed are worth using; with
        ``anticipation_s`` = 0 (the published law) these are the measured distances.
        """
        tau = self.params.anticipation_s
        if tau <= 0.0 or state.n_obstacles == 0:
            return state.distances
        d = state.interaction.anticipated
        np.einsum("ij,ij->i", state.D, state.obstacle_velocity, out=d)  # closing speed, D: obstacle → robot
        np.maximum(d, 0.0, out=d)
        d *= -tau
        d += state.distances
        return d

    def prepare(self, state: StepState) -> Interaction:
        """ν1 per obstacle, ν2 (closest obstacle, eq. 20, then the FOV guard) and the repelling obstacles:
        filled into ``state.interaction`` for the planner, the controller and the log."""
        p, it = self.params, state.interaction
        it.distances = self.effective_distances(state)
        it.nu2, it.nu1_max = proximities(it.distances, p.nu1, p.nu2, self._repulsion_reach, it.nu1, it.repels)
        if p.fov_guard_px > 0.0:
            # The kept centroid/area task does not bound the corners when rotation and tilt are released
            # (a rotated rectangle keeps μ20 + μ02): near the image border the released features return,
            # in proportion to the lost margin, before the target can leave the view.
            it.nu2 *= min(max(state.fov_margin_px / p.fov_guard_px, 0.0), 1.0)
        return it

    # ------------------------------------------------------------------ shared terms
    def output(self, state: StepState, visual_task_active: bool = True) -> ControlOutput:
        """The output buffer with this step's proximities; the caller fills its ``qd``."""
        it, out = state.interaction, self._out
        out.nu1 = it.nu1_max
        out.nu2 = it.nu2
        out.visual_task_active = visual_task_active
        return out

    def joint_repulsion(self, state: StepState) -> np.ndarray:
        """Σ_i J_Pᵢᵀ V_rep,i over the repelling obstacles (eqs. 21–22), in a buffer reused every step."""
        it = state.interaction
        q_rep = self._q_rep
        q_rep[:] = 0.0
        for i in it.repels.nonzero()[0].tolist():
            q_rep += joint_repulsion(state.closest_jacobian(i), repulsive_velocity(
                float(it.nu1[i]), state.D[i], self.params.repulsion, state.obstacle_velocity[i]))
        return q_rep

    def full_command(self, state: StepState) -> np.ndarray:
        """ṡ_com of eq. (25), both partitions (a buffer reused every step)."""
        return feature_command(state.s, state.s_des, state.s_des_dot, self.gamma_full, out=self._b)

    def kept_command(self, state: StepState) -> np.ndarray:
        """ṡ_com-1 of eq. (25), kept partition (a buffer reused every step)."""
        return feature_command(state.s1, state.s1_des, state.s1_des_dot, self.gamma_kept, out=self._b1)

    def full_task(self, state: StepState, b: np.ndarray, out: np.ndarray | None = None,
                  scale: float = 1.0) -> np.ndarray:
        """(L̂J)⁺ b (eq. 27 for b = ṡ_com), times ``scale``, into ``out`` if given."""
        return self.params.pinv.solve_task(state.L_hat, state.J, b, out=out, scale=scale)

    def joint_limit_term(self, state: StepState) -> np.ndarray:
        p = self.params
        if p.joint_limit_gain <= 0.0:
            return self._no_push
        return joint_limit_velocity(state.q, self.ctx.q_min, self.ctx.q_max, p.joint_limit_gain, p.joint_limit_band)

    def secondary(self, state: StepState, q_jl: np.ndarray) -> np.ndarray | None:
        """Lowest priority, in the null space of the full visual task: the posture pull and the joint-limit
        avoidance; None when neither is configured (the paper's law has no such term)."""
        p = self.params
        posture = p.posture_gain > 0.0
        if not (posture or p.joint_limit_gain > 0.0):
            return None
        q_sec = q_jl.copy()
        if posture:
            q_sec += posture_velocity(state.q, self.ctx.q_posture, p.posture_gain)
        if not q_sec.any():
            return None
        q_sec -= self.full_task(state, state.L_hat @ (state.J @ q_sec))
        return q_sec

    @abstractmethod
    def compute(self, state: StepState) -> ControlOutput:
        """The command of this step (after :meth:`prepare`; ``state`` has valid features if ``needs_features``)."""


def make_controller(params: ControllerParams, ctx: ControllerContext) -> Controller:
    from vsrun.control.controllers import controller_class

    return controller_class(params.kind)(params, ctx)
