"""The geometry the pass generators share (spheres in :mod:`vsrun.campaign.passes`, arm reaches in
:mod:`vsrun.campaign.arms`): distances to the dry run's capsules, points on their surfaces, the table."""

from __future__ import annotations

import numpy as np

__all__ = ["segment_distances", "unit", "orthonormal", "in_table", "surface_point"]


def segment_distances(points: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Distances (..., K) of points (..., 3) to the K segments ``ends`` (..., K, 2, 3) (broadcast)."""
    a, ab = ends[..., 0, :], ends[..., 1, :] - ends[..., 0, :]
    ap = points[..., None, :] - a
    s = np.clip((ap * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    diff = ap - s[..., None] * ab
    return np.sqrt((diff * diff).sum(-1))


def unit(v: np.ndarray) -> np.ndarray:
    """``v`` scaled to length 1."""
    return v / np.linalg.norm(v)


def orthonormal(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit ``n`` to a right-handed orthonormal basis."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = unit(np.cross(n, helper))
    return u, np.cross(n, u)


def in_table(p: np.ndarray, table: tuple[np.ndarray, np.ndarray] | None, margin: float) -> bool:
    """Whether ``p`` lies within ``margin`` of the table box (centre, half sizes); never without a table."""
    if table is None:
        return False
    centre, half = table
    return bool(np.all(np.abs(p - centre) < half + margin))


def surface_point(rng: np.random.Generator, ends: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
    """A point uniform on the capsule surface: its axis foot F and outward normal n."""
    a, b = ends
    axis = b - a
    L = float(np.linalg.norm(axis))
    if rng.random() < 2.0 * L / (2.0 * L + 4.0 * R):  # lateral area 2πRL against the two caps' 4πR²
        e = axis / L
        u, w = orthonormal(e)
        theta = rng.uniform(0.0, 2.0 * np.pi)
        return a + rng.random() * axis, np.cos(theta) * u + np.sin(theta) * w
    n = unit(rng.normal(size=3))
    return (a if n @ axis < 0.0 else b), n
