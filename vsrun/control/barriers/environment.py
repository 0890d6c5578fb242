"""Capsule–box barriers against the environment (table, floor): every capsule within ``env_detect_m`` of a
box of the scene, h = its surface distance − ``env_margin_m``, ∂h/∂q = nᵀ J_P at the closest axis point (n
from the box towards the capsule).

The row holds for the motion the arm makes, not only for the command. The joint servo tracks the integral
q_ref of the commands (:mod:`vsrun.sim.world`, a real velocity interface alike): q̇ = q̇_cmd + k_p e with its
tracking error e = q_ref − q decaying as e^(−k_p t) while it is not torque-limited. Over the control period Δt
the joints therefore move by q̇_cmd Δt + (1 − e^(−Δt/τ)) e, τ = 1/k_p = ``env_servo_s``, and the discrete
barrier h(q + Δq) ≥ (1 − γΔt) h, to first order, is

    ∂h/∂q q̇_cmd + ∂h/∂q e (1 − e^(−Δt/τ)) / Δt ≥ −γ h,

so the tracking error's share enters as the row's ∂h/∂t. After a command the servo could not follow (a
torque-limited reversal), e is what the arm still owes, and it moves that way whatever is commanded next.
``env_servo_s`` = 0 leaves the term out (the command alone)."""

from __future__ import annotations

import math

import numpy as np

from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState
from vsrun.safety.environment import BoxDistances

__all__ = ["EnvironmentBarrier", "servo_share"]


def servo_share(dt: float, tau: float) -> float:
    """(1 − e^(−Δt/τ)) / Δt: the rate at which a servo of time constant ``tau`` closes its tracking error,
    averaged over one period ``dt`` (0 for ``tau`` = 0: the term is off)."""
    return -math.expm1(-dt / tau) / dt if tau > 0.0 else 0.0


@register
class EnvironmentBarrier(Barrier):
    name = "environment"
    order = 1

    def __init__(self, params, ctx) -> None:
        self.params = params.barriers
        self.boxes = BoxDistances(ctx.boxes, ctx.n_capsules)
        self.max_rows = ctx.n_capsules * len(ctx.boxes)
        self._point_jac = np.zeros((3, ctx.nq))
        self._lag = np.zeros(ctx.nq)  # the servo's tracking error, times its share of this period
        self._share = servo_share(ctx.dt, self.params.env_servo_s)

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p, boxes, point_jac = self.params, self.boxes, self._point_jac
        robot = state.robot
        fixed_axis = robot.capsule_fixed_axis
        near = boxes.update(state.ends, robot.capsule_radii, reach=p.env_detect_m)
        if not near:
            return
        lag = self._lag
        np.subtract(state.q_ref, state.q, out=lag)
        lag *= self._share
        for b, k in near:
            i = fixed_axis[k]
            if i >= 0:  # a capsule turning about e_i only (link 1) has row i of J_P exactly 0
                n = boxes.normal[b, k].tolist()
                if n[i - 1] == 0.0 and n[i - 2] == 0.0:  # n ∥ e_i (link 1 over the floor): nᵀ J_P = 0 exactly
                    continue  # the test below would drop it; J_P need not be computed
            robot.point_jacobian(k, boxes.point[b, k], out=point_jac)
            g = np.matmul(boxes.normal[b, k], point_jac, out=rows.jacobian[rows.n])  # the next row, if kept
            if g @ g < 1e-12:  # a part the joints cannot move along n (link 1 over the floor): no constraint
                continue
            rows.append(float(boxes.distance[b, k]) - p.env_margin_m, float(g @ lag), p.env_gamma)
