"""Gradient planner of the desired variance: the analytic counterpart of the fuzzy planner (section IV.A).

During interaction the kept task is q̇ = (L̂1J)⁺ γ1 (s_des-1 − s1) (eq. 28, repulsion aside). Scaling the
desired variance by e^δ changes s_des-1 by δ e_var (e_var = s_des-1 on the variance entries, zero on the
centroid) and so moves the control point P at J_P (L̂1J)⁺ γ1 e_var δ. The obstacle distance changes at
the rate Dᵀ Ṗ (D the unit vector from the obstacle towards P), so

    g = γ1 Dᵀ J_P (L̂1J)⁺ e_var      [m/s per unit of ln(variance_des)]

is the sensitivity of the distance rate to the desired variance. The planner moves ln(variance_des) in
the sign of g (which increases the distance) at a rate that ramps from 0 at |g| = sensitivity_min to
rate_max at |g| ≥ sensitivity_sat: no change where the variance has no lever (the "0" of Fig. 2), and no
chattering around the threshold. The step is bounded by the same FOV/depth limits as the fuzzy planner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun.errors import PlannerError
from vsrun.planning.base import PlanningContext, PlanResult
from vsrun.planning.variance import VarianceBounds, integrate_variance, kept_task_motion, variance_direction

__all__ = ["GradientPlanner"]


@dataclass(slots=True)
class GradientPlanner:
    """Implements :class:`vsrun.planning.base.Planner`; stateless (ctx.s1_des is the integrator state).

    gamma: γ1 of eq. (25) (the paper's 3). rate_max: 1/s, largest |d ln(variance_des)/dt| (before ν2).
    sensitivity_min, sensitivity_sat: m/s, |g| where the rate starts and saturates.
    nu2_min: below this ν2 nothing changes. damping: λ of the damped (L̂1J)⁺.
    """

    gamma: float = 3.0
    rate_max: float = 0.3
    sensitivity_min: float = 0.005
    sensitivity_sat: float = 0.05
    nu2_min: float = 1e-3
    damping: float = 1e-3
    bounds: VarianceBounds = VarianceBounds()
    name: str = "gradient"

    def __post_init__(self) -> None:
        if not (self.gamma > 0.0 and self.rate_max > 0.0 and self.damping > 0.0):
            raise PlannerError(
                f"gradient: gamma, rate_max and damping must be > 0, got "
                f"{self.gamma:g}, {self.rate_max:g}, {self.damping:g}"
            )
        if not 0.0 <= self.sensitivity_min < self.sensitivity_sat:
            raise PlannerError(
                f"gradient: need 0 <= sensitivity_min < sensitivity_sat, got "
                f"{self.sensitivity_min:g}, {self.sensitivity_sat:g}"
            )

    def reset(self, s1_des: np.ndarray) -> None:
        del s1_des  # stateless, see the class docstring

    def sensitivity(self, ctx: PlanningContext) -> float:
        """g = γ1 Dᵀ J_P (L̂1J)⁺ e_var (module docstring)."""
        v = kept_task_motion(ctx, variance_direction(ctx), self.damping)
        return self.gamma * float(ctx.D.dot(v))

    def update(self, ctx: PlanningContext) -> PlanResult:
        if ctx.nu2 < self.nu2_min:
            return integrate_variance(ctx, 0.0, self.bounds)
        g = self.sensitivity(ctx)
        ramp = (abs(g) - self.sensitivity_min) / (self.sensitivity_sat - self.sensitivity_min)
        rate = ctx.nu2 * self.rate_max * min(max(ramp, 0.0), 1.0) * np.sign(g)
        return integrate_variance(ctx, float(rate), self.bounds)
