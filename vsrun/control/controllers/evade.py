"""``evade``: the avoidability reference. No visual task: the arm only moves away from the obstacles, as
fast as the joint speed and position limits allow, without touching the environment.

One small QP per step over x = (q̇, t): maximise t, the distance rate that every obstacle–capsule pair
within ``barriers.detect_m`` gets at least (pairs farther than the closest one by Δd may close by up to
γ Δd more), i.e.

    min  −t + ½ ε (‖q̇‖² + t²)   s.t.   t − n̂ᵀ J_P q̇ ≤ −n̂ᵀ v_obs + γ (d − d_min)   (ḋ ≥ t − γ (d − d_min)),
         environment barriers (hard), joint-limit barriers and speed limits as bounds.

ε is small, so the solution saturates the limits: the fastest escape of the worst pair. Without an
obstacle within reach the arm holds still. If even this QP is infeasible (the environment barriers
conflict with the limits), the arm stops.
"""

from __future__ import annotations

import numpy as np

from vsrun.control.barriers import BarrierSet, joint_bounds
from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.solvers.qp import DenseQP
from vsrun.control.state import StepState

EPSILON = 1e-4  # regularisation of the escape QP, small against the objective's unit weight on t
T_BOUND = 100.0  # m/s, a bound on t that never binds: daqp needs finite bounds on every variable


@register
class EvadeController(Controller):
    name = "evade"
    repulsion = False
    needs_features = False  # the target may leave the view: the episode goes on until the pass is over

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        nq = ctx.q_min.shape[0]
        self.barriers = BarrierSet.of(params, ctx, without=("obstacle", "fov"))  # its own obstacle rows
        self.qp = DenseQP(nq + 1, ctx.n_obstacles * ctx.n_capsules + self.barriers.rows.value.shape[0])
        self.qp.H[np.diag_indices(nq + 1)] = EPSILON
        self.qp.f[nq] = -1.0
        self.qp.lb[nq], self.qp.ub[nq] = -T_BOUND, T_BOUND

    def escape(self, state: StepState) -> tuple[np.ndarray, int, bool]:
        """(q̇, active rows, feasible) of the escape QP; q̇ = 0 without an obstacle within reach."""
        qp, nq, p = self.qp, state.q.shape[0], self.params.barriers
        pairs = state.pairs
        near = np.nonzero(pairs.surface < p.detect_m) if state.n_obstacles else ((), ())
        if len(near[0]) == 0:
            return np.zeros(nq), 0, True
        d_min = float(pairs.surface[near].min())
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
        if not qp.solve(r):
            return np.zeros(nq), 0, False
        return qp.x[:nq].copy(), qp.active_rows(r), True

    def compute(self, state: StepState) -> ControlOutput:
        it = state.interaction
        qd, active, ok = self.escape(state)
        return ControlOutput(qd=qd, nu1=it.nu1_max, nu2=it.nu2, visual_task_active=False,
                             active_barriers=active, infeasible=not ok)
