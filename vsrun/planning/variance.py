"""What the fuzzy and gradient planners share: the variance lever and the bounded integration of the
desired variance (paper sections III.D and IV.A).

During interaction (ν2 → 1) eq. (28) keeps only s1 = (centroid, variance) and servoes it with
q̇ = (L̂1J)⁺ (ṡ_des-1 + γ1 (s_des-1 − s1)). A planner changes only the desired variance; both variance
features (μ02 and μ20 for the non-symmetric set s) are scaled by the same factor so that their ratio, i.e.
the shape the camera is servoed to, is kept. Rates are therefore *relative*: r = d ln(variance_des)/dt.

For a target parallel to the image plane the variance scales as 1/Z² (Z the target depth), so a lower
desired variance makes the camera retract (section IV.A: "Decreasing the desired value of the variance
would increase the camera distance"). This relation is also what bounds the integration below.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from vsrun.control.pinv import fixed_damped_solve
from vsrun.errors import PlannerError
from vsrun.planning.base import PlanningContext, PlanResult
from vsrun.planning.rules import check_keys, number

__all__ = ["VarianceBounds", "variance_direction", "kept_task_motion", "integrate_variance"]


@dataclass(frozen=True, slots=True)
class VarianceBounds:
    """Limits of the desired-variance integration.

    fov_min_px: below this image-border margin the desired variance may not increase (the image of the
        target grows when the camera approaches).
    z_min, z_max: camera depth range (m); no increase of the variance at or below z_min, no decrease at
        or beyond z_max, applied to both the measured depth and the depth the desired variance implies.
    """

    fov_min_px: float = 30.0
    z_min: float = 0.12
    z_max: float = 0.6

    def __post_init__(self) -> None:
        # Messages start with the field name so that from_config can prefix the config key.
        if not self.fov_min_px >= 0.0:
            raise PlannerError(f"fov_min_px: must be >= 0, got {self.fov_min_px:g}")
        if not self.z_min > 0.0:
            raise PlannerError(f"z_min: must be > 0, got {self.z_min:g}")
        if not self.z_max > self.z_min:
            raise PlannerError(f"z_max: must be > z_min ({self.z_min:g}), got {self.z_max:g}")

    @classmethod
    def from_config(cls, node: Mapping, key: str) -> VarianceBounds:
        check_keys(node, key, ("fov_min_px", "z_min", "z_max"))
        values = {k: number(node[k], f"{key}.{k}") for k in ("fov_min_px", "z_min", "z_max")}
        try:
            return cls(**values)
        except PlannerError as exc:
            raise PlannerError(f"{key}.{exc}") from None


def variance_direction(ctx: PlanningContext) -> np.ndarray:
    """Change of s1 per unit relative increase of the desired variance: s1_des on the variance entries."""
    e = np.zeros(ctx.s1_des.shape[0])
    for i in ctx.variance_index:  # one or two entries: cheaper than fancy indexing
        e[i] = ctx.s1_des[i]
    return e


def kept_task_motion(ctx: PlanningContext, ds1: np.ndarray, damping: float) -> np.ndarray:
    """Velocity of the control point P, J_P (L̂1J)⁺ ds1, for a kept-task feature velocity ds1 (eq. 28).

    The damped minimum-norm inverse is a (k × k) solve, L1Jᵀ (L1J L1Jᵀ + λ² I)⁻¹ ds1: k ≤ 4, so this is
    a few µs where a general pinv (an SVD of k × nq) would dominate the planner's cost.
    """
    return ctx.J_P.dot(fixed_damped_solve(ctx.L1J, ds1, damping * damping))


def integrate_variance(ctx: PlanningContext, rate: float, bounds: VarianceBounds) -> PlanResult:
    """One step of d ln(var_des)/dt = rate, clipped so the FOV margin and the depth range are respected.

    The depth implied by the desired variance, Z_des = Z √(var / var_des) (variance ∝ 1/Z²), is bounded
    as well as the measured depth: otherwise the desired value would wind up while the camera lags.
    The clipping is exact for the step: the rate is limited so that Z_des lands on the bound.
    Centroid entries of s1_des are returned unchanged (held, section IV.B).
    """
    if ctx.dt <= 0.0:
        raise PlannerError(f"planning context: dt must be > 0, got {ctx.dt:g}")
    idx = ctx.variance_index
    s1_des = np.array(ctx.s1_des, dtype=float)
    s1_des_dot = np.zeros(s1_des.shape[0])
    # Python floats over the one or two variance entries (numpy calls on them cost more than the arithmetic).
    s1, des = ctx.s1.tolist(), s1_des.tolist()
    var, var_des = 0.0, 0.0
    for i in idx:
        var += s1[i]
        var_des += des[i]
    z = ctx.camera_depth
    z_des = z * math.sqrt(var / var_des) if var > 0.0 and var_des > 0.0 else z
    # A step r·dt of ln(var_des) moves ln(Z_des) by -r·dt/2.
    rate_lo = -2.0 / ctx.dt * max(0.0, math.log(bounds.z_max / max(z, z_des)))
    rate_hi = 2.0 / ctx.dt * max(0.0, math.log(min(z, z_des) / bounds.z_min)) if min(z, z_des) > 0 else 0.0
    if ctx.fov_margin_px < bounds.fov_min_px:
        rate_hi = 0.0
    rate = min(max(rate, rate_lo), rate_hi)
    if rate != 0.0:
        scale = math.exp(rate * ctx.dt)
        for i in idx:
            s1_des[i] = des[i] * scale
            s1_des_dot[i] = rate * s1_des[i]
    return PlanResult(s1_des=s1_des, s1_des_dot=s1_des_dot)
