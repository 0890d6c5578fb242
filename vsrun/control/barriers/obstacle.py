"""Velocity dampers against the obstacles (Faverjon–Tournassoud; NEO with the obstacle velocity): every
capsule within ``detect_m`` of an obstacle, h = d − d_s with d_s = ρ2 + ``margin_m``, ∂h/∂q = n̂ᵀ J_P
(eq. 22), ∂h/∂t = −n̂ᵀ v_obs (n̂ from the obstacle towards the robot point, eq. 21)."""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState

__all__ = ["ObstacleBarrier"]


@register
class ObstacleBarrier(Barrier):
    name = "obstacle"
    order = 0

    def __init__(self, params, ctx) -> None:
        self.params, self.d_s = params.barriers, params.nu1.rho2 + params.barriers.margin_m
        self.max_rows = ctx.n_obstacles * ctx.n_capsules
        self._pair = np.zeros((self.max_rows, 2), dtype=np.int64)  # (obstacle, capsule) of each new row

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p = self.params
        # nothing within reach of any obstacle's closest pair (over a few numbers, Python's min beats numpy's)
        if not min(state.distances.tolist(), default=np.inf) < p.detect_m:
            return
        pairs, start = state.pairs, rows.n
        rows.n = _obstacle_scalars(pairs.surface, pairs.normal, state.obstacle_velocity, p.detect_m, self.d_s,
                                   p.gamma, rows.scalars, self._pair, start)
        for i, (m, k) in enumerate(self._pair[: rows.n - start].tolist(), start):  # ∂h/∂q = n̂ᵀ J_P
            np.matmul(pairs.normal[m, k], state.pair_jacobian(m, k), out=rows.jacobian[i])


def _obstacle_scalars_numpy(surface: np.ndarray, normal: np.ndarray, velocity: np.ndarray, detect: float,
                            d_s: float, gamma: float, scalars: np.ndarray, pair: np.ndarray, n: int) -> int:
    """:func:`_obstacle_scalars` in numpy (its reference)."""
    for c, (m, k) in enumerate(zip(*np.nonzero(surface < detect), strict=True)):
        m, k = int(m), int(k)
        value, rate = float(surface[m, k]) - d_s, -float(normal[m, k] @ velocity[m])
        scalars[0, n], scalars[1, n], scalars[2, n] = value, rate, gamma
        pair[c] = m, k
        n += 1
    return n


@jit.kernel("int64(float64[:, ::1], float64[:, :, ::1], float64[:, ::1], float64, float64, float64, float64[:, ::1], "
            "int64[:, ::1], int64)", reference=_obstacle_scalars_numpy)
def _obstacle_scalars(surface, normal, velocity, detect, d_s, gamma, scalars, pair, n):
    """The scalars (h = d − d_s, ∂h/∂t = −n̂ᵀ v_obs, γ) of every obstacle × capsule pair within ``detect``,
    appended from row ``n`` obstacle by obstacle, and each pair into ``pair`` from 0; the new row count."""
    c = 0
    for m in range(surface.shape[0]):
        for k in range(surface.shape[1]):
            if surface[m, k] < detect:
                rate = -(normal[m, k, 0] * velocity[m, 0] + normal[m, k, 1] * velocity[m, 1]
                         + normal[m, k, 2] * velocity[m, 2])
                scalars[0, n], scalars[1, n], scalars[2, n] = surface[m, k] - d_s, rate, gamma
                pair[c, 0], pair[c, 1] = m, k
                n += 1
                c += 1
    return n
