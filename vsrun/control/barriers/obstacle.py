"""Velocity dampers against the obstacles (Faverjon–Tournassoud; NEO with the obstacle velocity): every
capsule within ``detect_m`` of an obstacle, h = d − d_s, ∂h/∂q = n̂ᵀ J_P (eq. 22), ∂h/∂t = −n̂ᵀ v_obs (n̂ from
the obstacle towards the robot point, eq. 21).

d_s is a protective separation distance built like ISO/TS 15066's S_p (:func:`separation_terms`): ρ2 +
``margin_m`` + the obstacle's approach speed over what the controller cannot see + the motion an acceleration
adds over it + the sensing uncertainty + the distance the obstacle still closes on a pair whose point retreats
as fast as the joints allow (:func:`retreat_deficit`, the robot's side S_r/S_s). Held for the step: ∂h/∂q is
the distance's alone. With every ``sp_*``
term at 0 it is ρ2 + ``margin_m``; the defaults give ρ2 + ``margin_m`` + (Δt + 20 ms) n̂ᵀv under oracle
sensing, where the reading's age and deviations are 0."""

from __future__ import annotations

import math

import numpy as np

from vsrun import jit
from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierParams, BarrierRows
from vsrun.control.state import StepState

__all__ = ["ObstacleBarrier", "separation_terms", "retreat_deficit"]


def separation_terms(state: StepState, p: BarrierParams, rho2: float) -> tuple[float, float]:
    """(d_0, T) of the protective separation distance d_s = d_0 + max(0, n̂ᵀ v_obs) T of every pair (S_p of
    ISO/TS 15066 read for a velocity damper, docs/safety.md):

    - T = a τ + n Δt + T_r: the age τ of the obstacle reading (the sensor's latency and sampling; 0 for the
      oracle) times ``sp_age``, ``sp_periods`` control periods Δt, the robot's reaction ``sp_reaction_s``
      (S_h = v_h T);
    - d_0 = ρ2 + ``margin_m`` + ½ a_max T² (an acceleration ``sp_accel_mps2`` over T) + k (σ_p + σ_v T) (the
      sensed position's and speed's standard deviations σ_p, σ_v, ``sp_sigma`` = k of them: Z_d)."""
    T = p.sp_age * state.obstacle_age_s + p.sp_periods * state.dt + p.sp_reaction_s
    d_0 = rho2 + p.margin_m
    if p.sp_accel_mps2 > 0.0 or p.sp_sigma > 0.0:  # only then: d_0 stays ρ2 + margin to the last bit
        d_0 += 0.5 * p.sp_accel_mps2 * T * T + p.sp_sigma * (state.obstacle_position_std
                                                           + state.obstacle_speed_std * T)
    return d_0, T


def retreat_deficit(D: float, speed: float, approach: float, retreat: float) -> float:
    """The distance an obstacle moving straight at ``speed`` still closes on a point at range ``D`` that recedes
    along the line of sight at ``retreat`` (m/s), ``approach`` = n̂ᵀ v_obs its closing speed now (S_r/S_s of
    ISO/TS 15066 for a velocity damper: what the robot cannot take away; docs/safety.md).

    The range to the fixed point is ρ(t) = √(b² + v² (t* − t)²), closest at t* = D v_n / v² at b = D √(1 − v_n²/v²).
    The gap shrinks while |ρ̇| = v² s / ρ exceeds v_r (s = t* − t the time to go), i.e. for s > s_r =
    v_r b / (v √(v² − v_r²)), and by ∫ (|ρ̇| − v_r) dt over that phase:

        Δ = D − √(b² + v² s_r²) − v_r (t* − s_r)     (0 when v_n ≤ v_r)

    which is D − b for a point that cannot move, and 0 for one that recedes as fast as the obstacle comes."""
    if not approach > retreat:
        return 0.0
    v2 = speed * speed
    t_closest = D * approach / v2
    b = D * math.sqrt(max(0.0, 1.0 - approach * approach / v2))
    s_r = retreat * b / (speed * math.sqrt(v2 - retreat * retreat))
    return max(0.0, D - math.sqrt(b * b + v2 * s_r * s_r) - retreat * (t_closest - s_r))


@register
class ObstacleBarrier(Barrier):
    name = "obstacle"
    order = 0

    def __init__(self, params, ctx) -> None:
        self.params, self.rho2 = params.barriers, params.nu1.rho2
        self.max_rows = ctx.n_obstacles * ctx.n_capsules
        self._pair = np.zeros((self.max_rows, 2), dtype=np.int64)  # (obstacle, capsule) of each new row
        self.qd_max, self._abs = ctx.qd_max, np.zeros(ctx.nq)

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p = self.params
        # nothing within reach of any obstacle's closest pair (over a few numbers, Python's min beats numpy's)
        if not min(state.distances.tolist(), default=np.inf) < p.detect_m:
            return
        d_0, T = separation_terms(state, p, self.rho2)
        pairs, start = state.pairs, rows.n
        rows.n = _obstacle_scalars(pairs.surface, pairs.normal, state.obstacle_velocity, p.detect_m, d_0, T,
                                   p.gamma, rows.scalars, self._pair, start)
        for i, (m, k) in enumerate(self._pair[: rows.n - start].tolist(), start):  # ∂h/∂q = n̂ᵀ J_P
            row = rows.jacobian[i]
            np.matmul(pairs.normal[m, k], state.pair_jacobian(m, k), out=row)
            if p.sp_retreat > 0.0 and rows.rate[i] < 0.0:  # an approaching obstacle: what the joints cannot undo
                v = state.obstacle_velocity[m]
                retreat = float(np.abs(row, out=self._abs) @ self.qd_max)  # max of n̂ᵀ J_P q̇ over |q̇| ≤ q̇_max
                rows.value[i] -= p.sp_retreat * retreat_deficit(
                    float(pairs.surface[m, k]) + float(state.obstacle_radii[m]), math.sqrt(float(v @ v)),
                    -float(rows.rate[i]), retreat)


def _obstacle_scalars_numpy(surface: np.ndarray, normal: np.ndarray, velocity: np.ndarray, detect: float,
                            d_0: float, T: float, gamma: float, scalars: np.ndarray, pair: np.ndarray, n: int) -> int:
    """:func:`_obstacle_scalars` in numpy (its reference)."""
    for c, (m, k) in enumerate(zip(*np.nonzero(surface < detect), strict=True)):
        m, k = int(m), int(k)
        rate = -float(normal[m, k] @ velocity[m])
        scalars[0, n], scalars[1, n], scalars[2, n] = float(surface[m, k]) - (d_0 + max(0.0, -rate) * T), rate, gamma
        pair[c] = m, k
        n += 1
    return n


@jit.kernel("int64(float64[:, ::1], float64[:, :, ::1], float64[:, ::1], float64, float64, float64, float64, "
            "float64[:, ::1], int64[:, ::1], int64)", reference=_obstacle_scalars_numpy)
def _obstacle_scalars(surface, normal, velocity, detect, d_0, T, gamma, scalars, pair, n):
    """The scalars (h = d − d_0 − max(0, n̂ᵀ v_obs) T, ∂h/∂t = −n̂ᵀ v_obs, γ) of every obstacle × capsule pair
    within ``detect``, appended from row ``n`` obstacle by obstacle, and each pair into ``pair`` from 0; the new
    row count."""
    c = 0
    for m in range(surface.shape[0]):
        for k in range(surface.shape[1]):
            if surface[m, k] < detect:
                rate = -(normal[m, k, 0] * velocity[m, 0] + normal[m, k, 1] * velocity[m, 1]
                         + normal[m, k, 2] * velocity[m, 2])
                scalars[0, n] = surface[m, k] - (d_0 + max(0.0, -rate) * T)
                scalars[1, n], scalars[2, n] = rate, gamma
                pair[c, 0], pair[c, 1] = m, k
                n += 1
                c += 1
    return n
