"""Final camera pose error against the desired pose, modulo the target's rotational symmetry.

Features are judged in feature space (``converged``); whether the camera reached the pose is a separate
question: a feature set can have zero error at a pose that is not the desired one (a false minimum, or an
orientation the features cannot tell apart). With ``goals`` the desired camera poses G_k · T* of
:func:`vsrun.vision.symmetry.symmetry_rotations` (one per symmetry rotation of the target), the error of a
pose T is taken against the goal nearest in rotation: position ‖p − p_k‖ and rotation angle of R_kᵀ R.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["pose_error"]


def _angle(R: np.ndarray) -> float:
    """Rotation angle (rad, in [0, π]) of the rotation matrix R: atan2(sin, cos), accurate near 0 and π
    (acos of the trace alone loses half the digits near 0)."""
    sin = 0.5 * math.hypot(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    return math.atan2(sin, 0.5 * (float(np.trace(R)) - 1.0))


def pose_error(T: np.ndarray, goals: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error deg) of the (4, 4) pose ``T`` against the nearest in rotation of the
    (K, 4, 4) equivalent desired poses ``goals``."""
    R, p = T[:3, :3], T[:3, 3]
    angles = [_angle(G[:3, :3].T @ R) for G in goals]
    k = int(np.argmin(angles))
    return float(np.linalg.norm(p - goals[k, :3, 3])), math.degrees(angles[k])
