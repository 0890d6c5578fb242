"""Depth barriers, hard: every target point at least ``depth_min_m`` in front of the camera, h = Z − Z_min for
the points within ``depth_detect_m`` of it (0: off). A point P = (xZ, yZ, Z) of the camera frame moves as
Ṗ = −v − ω × P under the camera twist (v, ω) (eq. 2), so Ż = [0, 0, −1, −yZ, xZ, 0] (v, ω) and ∂Z/∂q is that
row times J."""

from __future__ import annotations

import numpy as np

from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState

__all__ = ["DepthBarrier"]


@register
class DepthBarrier(Barrier):
    name = "depth"
    order = 3

    def __init__(self, params, ctx) -> None:
        self.params = params.barriers
        self.max_rows = ctx.n_points
        self._row = np.zeros(6)

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p = self.params
        if p.depth_min_m == 0.0:
            return
        for (x, y), Z in zip(state.xy, state.Z, strict=True):
            h = Z - p.depth_min_m
            if h < p.depth_detect_m:
                self._row[2:5] = -1.0, -y * Z, x * Z
                np.matmul(self._row, state.J, out=rows.append(h, 0.0, p.depth_gamma))
