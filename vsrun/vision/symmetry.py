"""Rotational symmetry of a planar target, and which feature sets are meant for which kind.

A planar object whose boundary is mapped onto itself by a rotation of 2π/n about its normal through its
centre has the cyclic symmetry C_n: n camera poses see the same image, so a pose error is only defined
modulo those n rotations (the rectangle: C2, 180°; a generic quadrilateral: C1, none). The order is computed
from the corners, not declared, so a new target shape needs no table entry.
"""

from __future__ import annotations

import numpy as np

from vsrun.errors import FeatureError

__all__ = ["symmetry_order", "symmetry_rotations", "SYMMETRIC_SETS", "NON_SYMMETRIC_SETS", "feature_target_note"]

# The sets eq. (23) builds for each kind of object (section III.D), and vsrun's orientation-complete set.
SYMMETRIC_SETS = ("s_prime",)
NON_SYMMETRIC_SETS = ("s", "tc", "tc_points", "tc_region", "tc_plus")

_REL_TOL = 1e-9  # a rotated corner within this fraction of the object's size of another corner: the same


def symmetry_order(corners: np.ndarray) -> int:
    """Largest n such that rotating the planar polygon ``corners`` (N, 2) by 2π/n about its vertex centroid
    maps every corner onto a corner (1: no rotational symmetry). A rotation that maps a polygon onto itself
    permutes its vertices, so its centre is the vertex centroid and n divides N."""
    c = np.asarray(corners, dtype=float)
    if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 3:
        raise FeatureError(f"symmetry: corners must have shape (N >= 3, 2), got {c.shape}")
    d = c - c.mean(axis=0)
    tol = _REL_TOL * float(np.abs(d).max())
    n_corners = d.shape[0]
    for n in range(n_corners, 1, -1):
        if n_corners % n:
            continue
        a = 2.0 * np.pi / n
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        rotated = d @ R.T
        gaps = np.linalg.norm(rotated[:, None, :] - d[None, :, :], axis=2).min(axis=1)
        if gaps.max() <= tol:
            return n
    return 1


def symmetry_rotations(corners_world: np.ndarray, order: int) -> np.ndarray:
    """(order, 4, 4) world transforms G_k, k = 0..order−1: rotation by 2πk/order about the normal of the planar
    ``corners_world`` (N, 3) through their centroid. G_k · T is the pose that sees what pose T sees."""
    p = np.asarray(corners_world, dtype=float)
    centre = p.mean(axis=0)
    normal = np.linalg.svd(p - centre)[2][2]  # the plane's least-variance direction
    K = np.array([[0.0, -normal[2], normal[1]], [normal[2], 0.0, -normal[0]], [-normal[1], normal[0], 0.0]])
    out = np.tile(np.eye(4), (order, 1, 1))
    for k in range(order):
        a = 2.0 * np.pi * k / order
        R = np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * K @ K  # Rodrigues
        out[k, :3, :3] = R
        out[k, :3, 3] = centre - R @ centre
    return out


def feature_target_note(features: str, order: int) -> str | None:
    """One line when feature set ``features`` is not meant for a target of symmetry ``order`` (None if it is)."""
    if features in SYMMETRIC_SETS and order == 1:
        return (f"warning: features={features} is meant for symmetric objects (s_x, s_y) but this target has no "
                f"rotational symmetry: use features=tc (orientation over (-pi, pi]) or features=s")
    if features in NON_SYMMETRIC_SETS and order > 1:
        return (f"warning: features={features} is meant for non-symmetric objects but this target is symmetric "
                f"under {360 // order} deg rotations (its odd moments carry no orientation, p_y's row vanishes "
                f"if it is centrally symmetric): use features=s_prime")
    return None
