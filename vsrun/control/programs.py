"""The small QPs of the barrier controllers, with what each does when it has no solution.

- :class:`EscapeProgram` (``evade``): over x = (q̇, t), maximise t, the distance rate that every
  obstacle–capsule pair within ``barriers.detect_m`` gets at least (pairs farther than the closest one by Δd
  may close by up to γ Δd more), i.e.

      min  −t + ½ ε (‖q̇‖² + t²)   s.t.   t − n̂ᵀ J_P q̇ ≤ −n̂ᵀ v_obs + γ (d − d_min)   (ḋ ≥ t − γ (d − d_min)),
           the hard barriers but the obstacle dampers, joint-limit barriers and speed limits as bounds.

  ε is small, so the solution saturates the limits: the fastest escape of the worst pair. Without an
  obstacle within reach the arm holds still (under :class:`CommandRate` it comes to rest as fast as the
  rate allows: the same QP without obstacle rows, whose ε term then picks the least q̇ that keeps the
  environment rows); if even this QP is infeasible (the environment barriers conflict with the limits), the
  arm stops.
- :class:`BarrierProgram` (``qp``, ``extended``): x = (q̇, σ), every registered barrier (the soft ones
  relaxed by the slack σ ≥ 0 at weight ``qp.fov``), joint bounds; its callers fill the objective's q̇
  block. When infeasible it asks the :class:`Fallback` policy it was given.
- :class:`RelaxedFallback` (the policy of ``qp`` and ``extended``): the same rows, solved lexicographically
  over x = (q̇, σ, δ). The environment rows (table, floor) and the joint bounds stay hard; the other hard rows
  (the obstacle dampers) are relaxed by one common δ ≥ 0, as little as any command within the bounds allows;
  then, with δ held there, the program's own objective with the FOV soft through σ:

      1.  δ* = min δ + ½ ε (‖q̇‖² + σ² + δ²)   s.t.   G_e q̇ ≤ h_e,   G_o q̇ − δ ≤ h_o,   G_f q̇ − σ ≤ h_f,   bounds
      2.  min  the program's objective         s.t.   the same, with δ ≤ δ*

  Every damper then keeps ḣ ≥ −γ h − δ*: the smallest uniform weakening that the joints can deliver, the
  fastest escape of the worst pair when the obstacle outruns the arm. The table is never given up: if even
  step 1 is infeasible (the environment rows conflict with the bounds), the arm stops.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from vsrun import jit
from vsrun.control.barriers import BarrierSet, joint_bounds
from vsrun.control.context import ControllerContext
from vsrun.control.output import ControlOutput
from vsrun.control.params import ControllerParams
from vsrun.control.solvers.qp import DenseQP
from vsrun.control.state import StepState

__all__ = ["EscapeProgram", "Fallback", "RelaxedFallback", "BarrierProgram", "KEPT_BARRIERS", "CommandRate",
           "relax_unkeepable"]

EPSILON = 1e-4  # regularisation of the escape QP, small against the objective's unit weight on t
T_BOUND = 100.0  # m/s, a bound on t that never binds: daqp needs finite bounds on every variable
SLACK_BOUND = 1e6  # px/s: the soft barriers' slack upper bound (daqp wants finite bounds); never binds
KEPT_BARRIERS = ("environment",)  # hard rows that no fallback relaxes: the static scene (table, floor)


class CommandRate:
    """The joint bounds narrowed to what the servo can follow from the last command: |q̇ − q̇_prev| ≤
    ``barriers.accel_radps2`` Δt, within the joint bounds (and never emptying them). A barrier row holds for the
    commanded q̇; a command that jumps between the vertices of the box from one step to the next is not what the
    arm then does, and the barrier does not hold for the motion."""

    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None:
        self.step = params.barriers.accel_radps2 * ctx.dt
        self.previous = np.zeros(ctx.nq)

    def reset(self) -> None:
        self.previous[:] = 0.0  # an episode starts at rest

    def narrow(self, lb: np.ndarray, ub: np.ndarray) -> None:
        if self.step > 0.0:
            np.minimum(np.maximum(lb, self.previous - self.step), ub, out=lb)
            np.maximum(np.minimum(ub, self.previous + self.step), lb, out=ub)

    def commanded(self, qd: np.ndarray | float) -> None:
        """Remember the step's command (0.0 for a stop)."""
        self.previous[:] = qd

    @property
    def moving(self) -> bool:
        """The rate is limited and the last command was not a stop: stopping now is not one step away."""
        return self.step > 0.0 and (self.previous.max() > 1e-9 or self.previous.min() < -1e-9)


class EscapeProgram:
    """The escape QP of the module docstring, its buffers allocated once."""

    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None:
        self.params, self.ctx = params, ctx
        nq = ctx.nq
        self.barriers = BarrierSet.of(params, ctx, without=("obstacle", "fov", "los"))  # own obstacle rows; no soft
        self.qp = DenseQP(nq + 1, ctx.n_obstacles * ctx.n_capsules + self.barriers.rows.value.shape[0])
        self.qp.H[np.diag_indices(nq + 1)] = EPSILON
        self.qp.f[nq] = -1.0
        self.qp.lb[nq], self.qp.ub[nq] = -T_BOUND, T_BOUND
        self.rate = CommandRate(params, ctx)

    def solve(self, state: StepState) -> tuple[np.ndarray, int, bool]:
        """(q̇, active rows, feasible); q̇ = 0 without an obstacle within reach, or when infeasible."""
        qp, nq, p = self.qp, state.q.shape[0], self.params.barriers
        pairs = state.pairs
        near = np.nonzero(pairs.surface < p.detect_m) if state.n_obstacles else ((), ())
        if len(near[0]) == 0 and not self.rate.moving:
            self.rate.commanded(0.0)
            return np.zeros(nq), 0, True
        d_min = float(pairs.surface[near].min()) if len(near[0]) else 0.0
        r = 0
        for m, k in zip(*near, strict=True):
            m, k = int(m), int(k)
            n = pairs.normal[m, k]
            np.matmul(n, state.pair_jacobian(m, k), out=qp.G[r, :nq])
            qp.G[r, :nq] *= -1.0
            qp.G[r, nq] = 1.0
            qp.h[r] = -float(n @ state.obstacle_velocity[m]) + p.gamma * (float(pairs.surface[m, k]) - d_min)
            r += 1
        rows = self.barriers.fill(state)
        # whole rows of G (C-contiguous, what the compiled constraint takes), t's column 0: the "slack" column
        # of BarrierRows.constraint, which is 0 on every hard row (all of them here)
        rows.constraint(qp.G[r:], qp.h[r:], slack=0.0)
        r += rows.n
        joint_bounds(state.q, self.ctx.q_min, self.ctx.q_max, self.ctx.qd_max, p, qp.lb[:nq], qp.ub[:nq])
        self.rate.narrow(qp.lb[:nq], qp.ub[:nq])
        if not qp.solve(r):
            self.rate.commanded(0.0)
            return np.zeros(nq), 0, False
        self.rate.commanded(qp.x[:nq])
        return qp.x[:nq].copy(), qp.active_rows(r), True


class Fallback(ABC):
    """What a barrier QP commands at a step where it has no solution."""

    @abstractmethod
    def command(self, state: StepState, program: BarrierProgram) -> ControlOutput:
        """The step's command, marked ``infeasible`` (``program``: the barrier QP as it failed, rows filled)."""


class RelaxedFallback(Fallback):
    """The lexicographic relaxation of the module docstring: the environment rows and joint bounds hard, the
    other hard rows relaxed by the least common δ, the FOV soft, then the program's objective. The rows are the
    program's own, as filled for the failed step (no barrier is evaluated twice)."""

    def __init__(self, params: ControllerParams, ctx: ControllerContext) -> None:
        self.params, self.nq = params, ctx.nq
        self.qp: DenseQP | None = None  # sized on the first call, from the program's rows
        self.delta = 0.0  # δ* of the last call (m/s for the obstacle dampers)

    def _allocate(self, program: BarrierProgram) -> DenseQP:
        nq = self.nq
        qp = DenseQP(nq + 2, program.qp.G.shape[0])
        qp.lb[nq:], qp.ub[nq:] = 0.0, SLACK_BOUND
        return qp

    def command(self, state: StepState, program: BarrierProgram) -> ControlOutput:
        nq, it, source = self.nq, state.interaction, program.qp
        qp = self.qp if self.qp is not None else self._allocate(program)
        self.qp = qp
        rows = program.barriers.rows
        n = rows.n
        qp.G[:n, : nq + 1] = source.G[:n]
        qp.h[:n] = source.h[:n]
        relaxed = rows.hard[:n].copy()  # hard rows but the kept barriers' get the δ column
        for name in KEPT_BARRIERS:
            relaxed[program.barriers.span(name)] = False
        qp.G[:n, nq + 1] = np.where(relaxed, -1.0, 0.0)
        qp.lb[:nq], qp.ub[:nq] = program.lb, program.ub
        qp.ub[nq + 1] = SLACK_BOUND
        # 1. the least δ the bounds and the kept rows allow
        qp.H[...] = 0.0
        qp.H[np.diag_indices(nq + 2)] = EPSILON
        qp.f[...] = 0.0
        qp.f[nq + 1] = 1.0
        if not qp.solve(n):  # the environment conflicts with the bounds: stop rather than give up the table
            self.delta = np.inf
            return ControlOutput(qd=np.zeros(nq), nu1=it.nu1_max, nu2=it.nu2, visual_task_active=False,
                                 infeasible=True)
        delta = max(float(qp.x[nq + 1]), 0.0)
        first = qp.x.copy()
        # 2. the program's objective with δ held at δ* (a relative tolerance for the solver's own)
        qp.ub[nq + 1] = delta * (1.0 + 1e-6) + 1e-9
        qp.H[: nq + 1, : nq + 1] = source.H
        qp.f[: nq + 1] = source.f
        qp.f[nq + 1] = 0.0
        x = qp.x if qp.solve(n) else first
        self.delta = float(x[nq + 1])
        return ControlOutput(qd=x[:nq].copy(), nu1=it.nu1_max, nu2=it.nu2, visual_task_active=True,
                             active_barriers=qp.active_rows(n), max_slack=max(float(x[nq]), 0.0), infeasible=True)


class BarrierProgram:
    """x = (q̇, σ): the registered barriers, soft ones relaxed by σ ≥ 0 at weight ``qp.fov``, joint bounds;
    ``fallback`` when infeasible. Callers fill ``qp.H[:nq, :nq]`` and ``qp.f[:nq]``."""

    def __init__(self, params: ControllerParams, ctx: ControllerContext, fallback: Fallback) -> None:
        self.params, self.ctx, self.fallback = params, ctx, fallback
        self.nq = nq = ctx.nq
        self.barriers = BarrierSet.of(params, ctx)
        self.qp = DenseQP(nq + 1, self.barriers.rows.value.shape[0])
        self.qp.lb[nq], self.qp.ub[nq] = 0.0, SLACK_BOUND
        self.lb, self.ub = self.qp.lb[:nq], self.qp.ub[:nq]  # the bounds on q̇ (views)
        self.qp.H[nq, nq] = params.qp.fov
        self.rate = CommandRate(params, ctx)

    def solve(self, state: StepState, visual_task_active: bool = True) -> ControlOutput:
        """Constrain, solve; the command with what the QP did (or the fallback's)."""
        nq, qp, it = self.nq, self.qp, state.interaction
        rows = self.barriers.fill(state)
        rows.constraint(qp.G, qp.h, slack=-1.0)  # σ relaxes the soft rows only
        joint_bounds(state.q, self.ctx.q_min, self.ctx.q_max, self.ctx.qd_max, self.params.barriers,
                     self.lb, self.ub)
        self.rate.narrow(self.lb, self.ub)
        if rows.n:
            relax_unkeepable(qp.G[: rows.n, :nq], qp.h[: rows.n], self.lb, self.ub, rows.hard[: rows.n])
        if qp.solve(rows.n):
            out = ControlOutput(qd=qp.x[:nq], nu1=it.nu1_max, nu2=it.nu2, visual_task_active=visual_task_active,
                                active_barriers=qp.active_rows(rows.n), max_slack=max(float(qp.x[nq]), 0.0))
        else:
            out = self.fallback.command(state, self)
        self.rate.commanded(out.qd)
        return out


def relax_unkeepable_numpy(G: np.ndarray, h: np.ndarray, lb: np.ndarray, ub: np.ndarray, hard: np.ndarray) -> int:
    """:func:`relax_unkeepable` in numpy (its reference)."""
    best = np.minimum(G * lb, G * ub).sum(axis=1)  # min of G_r q̇ over lb ≤ q̇ ≤ ub, row by row
    unkeepable = hard & (best > h)
    h[unkeepable] = best[unkeepable] + 1e-9 * (1.0 + np.abs(best[unkeepable]))
    return int(np.count_nonzero(unkeepable))


@jit.kernel("int64(float64[:, :], float64[::1], float64[::1], float64[::1], boolean[::1])",
            reference=relax_unkeepable_numpy)
def relax_unkeepable(G, h, lb, ub, hard):
    """Hard rows that no q̇ within the bounds can keep on its own (a pair the joints cannot pull apart fast
    enough, like link 1 next to the base) are relaxed to the best the bounds allow: min over the box of
    G_r q̇ (the fastest escape of that pair). Kept as they are, they would make every step infeasible
    without any command being able to help them. Returns how many rows were relaxed (G may be a column
    slice: any layout)."""
    relaxed = 0
    for r in range(G.shape[0]):
        if not hard[r]:
            continue
        best = 0.0
        for j in range(G.shape[1]):
            best += min(G[r, j] * lb[j], G[r, j] * ub[j])
        if best > h[r]:
            h[r] = best + 1e-9 * (1.0 + abs(best))
            relaxed += 1
    return relaxed
