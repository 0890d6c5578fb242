"""``qp``: one small QP per control step over x = (q̇, σ) that keeps the constraints eq. (24) cannot.

Objective (weights from ``controller.qp``), with A = L̂J, b = ṡ_com and A1 = L̂1J, b1 = ṡ_com-1 (eq. 25):

    w_k ‖A1 q̇ − b1‖² + (1 − ν2) ‖A q̇ − b‖² + w_p ‖q̇ − k_p (q* − q)‖² + w_d ‖q̇‖² + w_f σ²

— the kept task with high weight, the released features weighted by (1 − ν2) as eq. (24) does (ν2 of
eq. 20; the planner still sets the desired kept features), the posture lowest.

Constraints (:mod:`vsrun.control.barriers`):
- obstacle velocity dampers with the obstacle velocity, n̂ᵀ(J_P q̇ − v_obs) ≥ −γ (d − d_s), d_s the protective
  separation distance (:mod:`vsrun.control.barriers.obstacle`), on every capsule within the detection
  distance — hard;
- environment (table, floor) the same way, without a velocity term — hard;
- field of view ±(L_point J) q̇ ≤ γ_f (bound ∓ s) per image coordinate near a border — soft, through the
  one slack σ ≥ 0 (px/s) shared by every FOV row, at weight w_f;
- joint position limits as barriers and the speed limits, as bounds on q̇.

Feasibility policy (the order in which constraints give way):
1. the visual task is an objective, never a constraint: it gives way first, to anything;
2. the FOV gives way next, through σ, but only as much as the hard constraints force (w_f ≫ the task);
3. obstacle and environment barriers and the joint bounds never give way, except a barrier that no
   command within the bounds can keep even alone (:func:`vsrun.control.programs.relax_unkeepable`): it
   asks for the fastest escape of its pair instead. When the rest cannot all hold
   (the obstacle pushes the arm faster than its speed limits allow, or squeezes it against the table),
   the QP is infeasible and that step goes to :class:`~vsrun.control.programs.RelaxedFallback`: the
   environment rows and the joint bounds stay hard, the obstacle dampers give way by the least common rate
   δ the joints allow (every damper keeps ḣ ≥ −γ h − δ), the FOV stays soft, and the same objective picks
   the command among those. Such steps are counted in ``qp_infeasible_steps`` with the time of the first.
Why: a lost view can be regained, a collision cannot; the table does not move, so it is never traded for an
obstacle; and one common rate deficit compares the dampers in their own unit (m/s), never against pixels.
"""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.controllers import register
from vsrun.control.controllers.base import Controller, ControlOutput
from vsrun.control.laws import Tasks
from vsrun.control.programs import BarrierProgram, RelaxedFallback
from vsrun.control.state import StepState


@register
class QpController(Controller):
    name = "qp"
    solves_qp = True
    uses_planner = True
    repulsion = False  # the barriers replace the repulsion of eqs. (21)–(22)

    def __init__(self, params, ctx) -> None:
        super().__init__(params, ctx)
        w = params.qp
        self.tasks = Tasks.of(params, ctx, kept_weight=w.kept, posture_weight=w.posture)
        self.program = BarrierProgram(params, ctx, fallback=RelaxedFallback(params, ctx))
        self._no_posture = np.zeros(self.program.nq)

    def reset(self) -> None:
        self.program.rate.reset()

    def objective(self, state: StepState, nu2: float) -> None:
        """H and f of the weighted task sum (the module docstring)."""
        tasks, qp = self.tasks, self.program.qp
        full, kept, posture = tasks.full, tasks.kept, tasks.posture
        b1 = kept.command(state)
        b = full.command(state) if nu2 < 1.0 else b1  # b unused at ν2 = 1
        task_objective(kept.interaction(state), state.J, b1, full.interaction(state), b, nu2, kept.weight,
                       posture.weight + self.params.qp.damping, posture.weight,
                       posture.command(state) if posture.active else self._no_posture, qp.H, qp.f)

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
    """L J (rows of the interaction matrix times the camera Jacobian), for :func:`task_objective`."""
    A = np.empty((L.shape[0], J.shape[1]))
    for r in range(L.shape[0]):
        for j in range(J.shape[1]):
            s = 0.0
            for c in range(L.shape[1]):
                s += L[r, c] * J[c, j]
            A[r, j] = s
    return A
