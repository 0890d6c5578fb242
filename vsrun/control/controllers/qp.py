"""``qp``: one small QP per control step over x = (q̇, σ) that keeps the constraints eq. (24) cannot.

Objective (weights from ``controller.qp``), with A = L̂J, b = ṡ_com and A1 = L̂1J, b1 = ṡ_com-1 (eq. 25):

    w_k ‖A1 q̇ − b1‖² + (1 − ν2) ‖A q̇ − b‖² + w_p ‖q̇ − k_p (q* − q)‖² + w_d ‖q̇‖² + w_f σ²

— the kept task with high weight, the released features weighted by (1 − ν2) as eq. (24) does (ν2 of
eq. 20; the planner still sets the desired kept features), the posture lowest.

Constraints (:mod:`vsrun.control.barriers`):
- obstacle velocity dampers with the obstacle velocity, n̂ᵀ(J_P q̇ − v_obs) ≥ −γ (d − d_s), d_s = ρ2 + margin,
  on every capsule within the detection distance — hard;
- environment (table, floor) the same way, without a velocity term — hard;
- field of view ±(L_point J) q̇ ≤ γ_f (bound ∓ s) per image coordinate near a border — soft, through the
  one slack σ ≥ 0 (px/s) shared by every FOV row, at weight w_f;
- joint position limits as barriers and the speed limits, as bounds on q̇.

Feasibility policy (the order in which constraints give way):
1. the visual task is an objective, never a constraint: it gives way first, to anything;
2. the FOV gives way next, through σ, but only as much as the hard constraints force (w_f ≫ the task);
3. obstacle and environment barriers and the joint bounds never give way, except a barrier that no
   command within the bounds can keep even alone (:func:`relax_unkeepable`): it asks for the fastest
   escape of its pair instead. When the rest cannot all hold
   (the obstacle pushes the arm faster than its speed limits allow, or squeezes it against the table),
   the QP is infeasible: that step falls back to ``evade`` (the fastest escape that keeps the
   environment barriers and bounds), and is counted in ``qp_infeasible_steps`` with the time of the first.
Why: a lost view can be regained, a collision cannot; and a best-effort escape is better defined than a
least-squares violation of barriers whose units (m, px) do not compare.
"""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.barriers import BarrierSet, joint_bounds
from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.controllers.evade import EvadeController
from vsrun.control.solvers.qp import DenseQP
from vsrun.control.state import StepState
from vsrun.control.tasks import posture_velocity


class BarrierProgram:
    """The constraint side shared by the barrier QPs (``qp``, ``extended``): x = (q̇, σ), hard obstacle and
    environment barriers, FOV rows relaxed by the slack σ ≥ 0 at weight ``qp.fov``, joint bounds; and
    the fallback to ``evade`` when infeasible. Callers fill ``qp.H[:nq, :nq]`` and ``qp.f[:nq]``."""

    def __init__(self, controller: Controller) -> None:
        params, ctx = controller.params, controller.ctx
        self.params, self.ctx = params, ctx
        self.nq = nq = ctx.q_min.shape[0]
        self.barriers = BarrierSet.of(params, ctx)
        self.qp = DenseQP(nq + 1, self.barriers.rows.value.shape[0])
        self.qp.lb[nq], self.qp.ub[nq] = 0.0, SLACK_BOUND
        self.lb, self.ub = self.qp.lb[:nq], self.qp.ub[:nq]  # the bounds on q̇ (views)
        self.qp.H[nq, nq] = params.qp.fov
        self.fallback = EvadeController(params, ctx)

    def solve(self, state: StepState, visual_task_active: bool = True) -> ControlOutput:
        """Constrain, solve; the command with what the QP did (or the ``evade`` fallback)."""
        nq, qp, it = self.nq, self.qp, state.interaction
        rows = self.barriers.fill(state)
        rows.constraint(qp.G, qp.h, slack=-1.0)  # σ relaxes the FOV rows only
        joint_bounds(state.q, self.ctx.q_min, self.ctx.q_max, self.ctx.qd_max, self.params.barriers,
                     self.lb, self.ub)
        if rows.n:
            relax_unkeepable(qp.G[: rows.n, :nq], qp.h[: rows.n], self.lb, self.ub, rows.hard[: rows.n])
        nu1 = it.nu1_max
        if qp.solve(rows.n):
            return ControlOutput(qd=qp.x[:nq], nu1=nu1, nu2=it.nu2, visual_task_active=visual_task_active,
                                 active_barriers=qp.active_rows(rows.n), max_slack=max(float(qp.x[nq]), 0.0))
        qd, active, _ = self.fallback.escape(state)
        return ControlOutput(qd=qd, nu1=nu1, nu2=it.nu2, visual_task_active=False, active_barriers=active,
                             infeasible=True)


SLACK_BOUND = 1e6  # px/s: the FOV slack's upper bound (daqp wants finite bounds); never binds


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


@register
class QpController(Controller):
    name = "qp"
    uses_planner = True
    repulsion = False  # the barriers replace the repulsion of eqs. (21)–(22)

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        self.program = BarrierProgram(self)
        self._no_posture = np.zeros(self.program.nq)

    def objective(self, state: StepState, nu2: float) -> None:
        """H and f of the weighted task sum (the module docstring)."""
        w, qp = self.params.qp, self.program.qp
        b1 = self.kept_command(state)
        b = self.full_command(state) if nu2 < 1.0 else b1  # b unused at ν2 = 1
        gain = self.params.posture_gain
        posture = posture_velocity(state.q, self.ctx.q_posture, gain) if gain > 0.0 else self._no_posture
        task_objective(state.L1_hat, state.J, b1, state.L_hat, b, nu2, w.kept, w.posture + w.damping, w.posture,
                       posture, qp.H, qp.f)

    def compute(self, state: StepState) -> ControlOutput:
        self.objective(state, state.interaction.nu2)
        return self.program.solve(state)


def task_objective_numpy(L1: np.ndarray, J: np.ndarray, b1: np.ndarray, L: np.ndarray, b: np.ndarray, nu2: float,
                         kept: float, diagonal: float, posture_weight: float, posture: np.ndarray, H: np.ndarray,
                         f: np.ndarray) -> None:
    """:func:`task_objective` in numpy (its reference)."""
    nq = J.shape[1]
    A1 = L1 @ J
    Hq, fq = H[:nq, :nq], f[:nq]
    np.matmul(A1.T, A1, out=Hq)
    Hq *= kept
    np.matmul(A1.T, b1, out=fq)
    fq *= -kept
    if nu2 < 1.0:
        A = L @ J
        Hq += (1.0 - nu2) * (A.T @ A)
        fq -= (1.0 - nu2) * (A.T @ b)
    Hq[np.diag_indices(nq)] += diagonal
    fq -= posture_weight * posture


@jit.kernel("void(float64[:, ::1], float64[:, ::1], float64[::1], float64[:, ::1], float64[::1], float64, float64, "
            "float64, float64, float64[::1], float64[:, ::1], float64[::1])", reference=task_objective_numpy)
def task_objective(L1, J, b1, L, b, nu2, kept, diagonal, posture_weight, posture, H, f):
    """The q̇ block of H and f of :meth:`QpController.objective`: H = w_k A1ᵀA1 (+ (1 − ν2) AᵀA) + (w_p + w_d) I,
    f = −w_k A1ᵀb1 (− (1 − ν2) Aᵀb) − w_p posture, with A1 = L1 J, A = L J (the same sums in the same
    grouping in loops and in numpy)."""
    nq = J.shape[1]
    A1 = _task_jacobian(L1, J)
    full = nu2 < 1.0
    A = _task_jacobian(L, J) if full else A1
    for i in range(nq):
        for j in range(nq):
            s = 0.0
            for r in range(A1.shape[0]):
                s += A1[r, i] * A1[r, j]
            h = s * kept
            if full:
                s = 0.0
                for r in range(A.shape[0]):
                    s += A[r, i] * A[r, j]
                h += (1.0 - nu2) * s
            H[i, j] = h + diagonal if i == j else h
        s = 0.0
        for r in range(A1.shape[0]):
            s += A1[r, i] * b1[r]
        g = s * -kept
        if full:
            s = 0.0
            for r in range(A.shape[0]):
                s += A[r, i] * b[r]
            g -= (1.0 - nu2) * s
        f[i] = g - posture_weight * posture[i]


@jit.helper
def _task_jacobian(L, J):
    """L J (rows of the interaction matrix times the camera Jacobian), for :func:`_objective_kernel`."""
    A = np.empty((L.shape[0], J.shape[1]))
    for r in range(L.shape[0]):
        for j in range(J.shape[1]):
            s = 0.0
            for c in range(L.shape[1]):
                s += L[r, c] * J[c, j]
            A[r, j] = s
    return A
