"""The velocity interface of the robot: what happens to a joint-velocity command before it is applied.

Both the simulated world and any real low-level controller apply these two rules, in this order:
1. speed limits: the whole vector is scaled down, so the commanded direction (and with it the task
   the controller solved for, eqs. 24–28) is preserved;
2. position limits: a joint may stop at its limit but is never carried past it within one step.
"""

from __future__ import annotations

import numpy as np

__all__ = ["scale_to_speed_limits", "enforce_position_limits"]


def scale_to_speed_limits(qd: np.ndarray, qd_max: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``qd / max(1, max_i |qd_i| / qd_max_i)``: the largest uniform scaling that respects every limit."""
    ratio = float((np.abs(qd) / qd_max).max())
    scale = 1.0 / ratio if ratio > 1.0 else 1.0
    if out is None:
        return qd * scale
    np.multiply(qd, scale, out=out)
    return out


def enforce_position_limits(q: np.ndarray, qd: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
                            dt: float) -> np.ndarray:
    """Clip each joint's velocity so that ``q + qd dt`` stays in ``[q_min, q_max]``.

    The bounds are widened to include 0, so a joint already outside its range (by numerical drift) is
    stopped, never kicked back at an arbitrary speed.
    """
    if dt <= 0.0:
        raise ValueError(f"dt must be positive, got {dt}")
    # np.minimum/np.maximum on preallocated temporaries: a third of np.clip's cost on 7 joints
    lower = np.subtract(q_min, q)
    lower /= dt
    np.minimum(lower, 0.0, out=lower)
    upper = np.subtract(q_max, q)
    upper /= dt
    np.maximum(upper, 0.0, out=upper)
    np.maximum(qd, lower, out=lower)
    return np.minimum(lower, upper, out=upper)
