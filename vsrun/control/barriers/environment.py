"""Capsule–box barriers against the environment (table, floor): every capsule within ``env_detect_m`` of a
box of the scene, h = its surface distance − ``env_margin_m``, ∂h/∂q = nᵀ J at the closest axis point (n
from the box towards the capsule)."""

from __future__ import annotations

import numpy as np

from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState
from vsrun.safety.environment import BoxDistances

__all__ = ["EnvironmentBarrier"]


@register
class EnvironmentBarrier(Barrier):
    name = "environment"
    order = 1

    def __init__(self, params, ctx) -> None:
        self.params = params.barriers
        self.boxes = BoxDistances(ctx.boxes, ctx.n_capsules)
        self.max_rows = ctx.n_capsules * len(ctx.boxes)
        self._point_jac = np.zeros((3, ctx.nq))

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p, boxes, point_jac = self.params, self.boxes, self._point_jac
        robot = state.robot
        fixed_axis = robot.capsule_fixed_axis
        for b, k in boxes.update(state.ends, robot.capsule_radii, reach=p.env_detect_m):
            i = fixed_axis[k]
            if i >= 0:  # a capsule turning about e_i only (link 1) has row i of J_P exactly 0
                n = boxes.normal[b, k].tolist()
                if n[i - 1] == 0.0 and n[i - 2] == 0.0:  # n ∥ e_i (link 1 over the floor): nᵀ J_P = 0 exactly
                    continue  # the test below would drop it; J_P need not be computed
            robot.point_jacobian(k, boxes.point[b, k], out=point_jac)
            g = np.matmul(boxes.normal[b, k], point_jac, out=rows.jacobian[rows.n])  # the next row, if kept
            if g @ g < 1e-12:  # a part the joints cannot move along n (link 1 over the floor): no constraint
                continue
            rows.append(float(boxes.distance[b, k]) - p.env_margin_m, 0.0, p.env_gamma)
