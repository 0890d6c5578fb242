"""Joint position limits as barriers, with the speed limits, as bounds on q̇."""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.barriers.base import BarrierParams

__all__ = ["joint_bounds"]


def joint_bounds(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray, p: BarrierParams,
                 lb: np.ndarray, ub: np.ndarray) -> None:
    """Speed limits and joint-limit barriers as bounds: ±q̇ ≤ γ_q (distance to the limit − margin), never
    tighter than 0 towards a limit already crossed by drift (the barrier then only forbids going further)."""
    _joint_bounds(q, q_min, q_max, qd_max, p.joint_margin_rad, p.joint_gamma, lb, ub)


def _joint_bounds_numpy(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray, margin: float,
                        gamma: float, lb: np.ndarray, ub: np.ndarray) -> None:
    """:func:`joint_bounds` in numpy (the reference of :func:`_joint_bounds`)."""
    np.subtract(q_max - margin, q, out=ub)
    ub *= gamma
    np.maximum(ub, 0.0, out=ub)
    np.minimum(ub, qd_max, out=ub)
    np.subtract(q_min + margin, q, out=lb)
    lb *= gamma
    np.minimum(lb, 0.0, out=lb)
    np.maximum(lb, -qd_max, out=lb)


@jit.kernel("void(float64[::1], float64[::1], float64[::1], float64[::1], float64, float64, float64[::1], "
            "float64[::1])", reference=_joint_bounds_numpy)
def _joint_bounds(q, q_min, q_max, qd_max, margin, gamma, lb, ub):
    """:func:`joint_bounds` joint by joint (the same operations in the same order)."""
    for i in range(q.shape[0]):
        ub[i] = min(max(((q_max[i] - margin) - q[i]) * gamma, 0.0), qd_max[i])
        lb[i] = max(min(((q_min[i] + margin) - q[i]) * gamma, 0.0), -qd_max[i])
