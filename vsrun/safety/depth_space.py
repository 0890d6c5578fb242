"""Robot–obstacle distances from a depth image, with the occluded space (Flacco, Kröger, De Luca and Khatib,
ICRA 2012 and J. Intell. Robot. Syst. 2014).

A depth pixel sees the first surface along its frustum; whatever lies behind it is unseen, so the pixel's
frustum from its reading to the far side of the robot counts as possibly occupied (Flacco 2014). vsrun covers
that frustum by a capsule, its *shadow*: the axis runs along the pixel's ray from the reading, moved
``k σ`` towards the camera (the depth noise), to the range beyond which no point of the ray can be closer to
a robot capsule; the radius is the frustum's at that range. The distance of a robot capsule to the obstacle is
the smallest distance to the shadows, a capsule–capsule distance (:func:`vsrun.safety.distance.
segment_pair_distances`). It is never larger than the distance to the true surface seen by the pixels, up to
the noise beyond k σ and what no pixel sees (docs/safety.md).

Truncating a shadow loses nothing: the point of the ray {c + s u, s ≥ s_0} closest to a point y is at
s = max(s_0, uᵀ(y − c)) ≤ max(s_0, |y − c|), so a ray cut at the largest range of the robot's capsule ends has
the same distance to every capsule axis. For the same reason the tiles whose rays pass farther than ``reach``
from the robot (:func:`tiles_near`) cannot give a distance under ``reach``: they need not be read at all.
"""

from __future__ import annotations

import math

import numpy as np

from vsrun import jit
from vsrun.safety.distance import (
    TIE_M,
    PairDistances,
    pair_distances_numpy,
    segment_pair_distances_numpy,
    segment_params,
)

__all__ = ["far_range", "tiles_near", "robot_pixels", "shadows", "closest_shadows", "surface_distances"]


def surface_distances_numpy(ends: np.ndarray, capsule_radii: np.ndarray, axes: np.ndarray, radii: np.ndarray,
                            out: np.ndarray) -> None:
    """:func:`surface_distances` by :func:`vsrun.safety.distance.segment_pair_distances_numpy` (its reference)."""
    n, K = axes.shape[0], ends.shape[0]
    pairs = segment_pair_distances_numpy(ends, capsule_radii, axes, radii, PairDistances.allocate(n, K),
                                   np.empty((n, K, 3)), np.empty((n, K)))
    out[:] = pairs.surface


@jit.kernel("void(float64[:, :, ::1], float64[::1], float64[:, :, ::1], float64[::1], float64[:, ::1])",
            reference=surface_distances_numpy)
def surface_distances(ends, capsule_radii, axes, radii, out):
    """``out`` (n, K): the surface distance of every capsule ``axes`` (n, 2, 3) with ``radii`` (n,) to every
    robot capsule (``ends`` (K, 2, 3), ``capsule_radii`` (K,)), by the clamped segment–segment closest points of
    :func:`vsrun.safety.distance.segment_pair_distances`, operation for operation."""
    for m in range(axes.shape[0]):
        e = 0.0
        for j in range(3):
            e += (axes[m, 1, j] - axes[m, 0, j]) ** 2
        for k in range(ends.shape[0]):
            a = b = c = f = 0.0
            for j in range(3):
                d1 = ends[k, 1, j] - ends[k, 0, j]
                d2 = axes[m, 1, j] - axes[m, 0, j]
                r = ends[k, 0, j] - axes[m, 0, j]
                a += d1 * d1
                b += d1 * d2
                c += d1 * r
                f += d2 * r
            s, t = segment_params(a, b, c, e, f)
            dist2 = 0.0
            for j in range(3):
                delta = (ends[k, 0, j] + s * (ends[k, 1, j] - ends[k, 0, j])) - (axes[m, 0, j] + t * (axes[m, 1, j]
                                                                                                 - axes[m, 0, j]))
                dist2 += delta * delta
            out[m, k] = math.sqrt(dist2) - capsule_radii[k] - radii[m]


def far_range(origin: np.ndarray, ends: np.ndarray, capsule_radii: np.ndarray, extra: float = 0.0) -> float:
    """The largest range from ``origin`` of a point of the robot's capsules (ends (K, 2, 3), radii (K,)),
    plus ``extra``."""
    return float((np.linalg.norm(ends - origin, axis=2).max(axis=1) + capsule_radii).max() + extra)


def tiles_near(origin: np.ndarray, tile_directions: np.ndarray, tile_angle: np.ndarray, ends: np.ndarray,
               capsule_radii: np.ndarray, reach: float) -> np.ndarray:
    """(T,) bool: the tiles whose frusta (unit mean rays ``tile_directions`` (T, 3), half-angles ``tile_angle``)
    come within ``reach`` of a robot capsule. A tile is covered to the range R past which every point is farther
    than ``reach`` from the robot by a capsule of radius R tan(angle) around its mean ray (a point at range ρ
    within that angle of the ray is within ρ tan(angle) of it)."""
    R = far_range(origin, ends, capsule_radii, reach)
    T = tile_directions.shape[0]
    axes = np.empty((T, 2, 3))
    axes[:, 0] = origin
    axes[:, 1] = origin + R * tile_directions
    surface = np.empty((T, len(capsule_radii)))
    surface_distances(ends, capsule_radii, axes, R * np.tan(np.minimum(tile_angle, 1.5)), surface)
    return surface.min(axis=1) <= reach


def robot_pixels(points: np.ndarray, ends: np.ndarray, capsule_radii: np.ndarray, pad: np.ndarray) -> np.ndarray:
    """(n,) bool: the readings ``points`` (n, 3) that the robot's own capsules explain, within ``pad`` (n,) of
    their surface (the reading's noise and footprint)."""
    out = np.zeros(points.shape[0], dtype=bool)
    if points.shape[0]:
        _robot_pixels(points, ends, capsule_radii, pad, out)
    return out


def _robot_pixels_numpy(points: np.ndarray, ends: np.ndarray, capsule_radii: np.ndarray, pad: np.ndarray,
                        out: np.ndarray) -> None:
    """:func:`_robot_pixels` by :func:`vsrun.safety.distance.pair_distances_numpy` (its reference)."""
    n, K = points.shape[0], len(capsule_radii)
    pairs = pair_distances_numpy(ends, capsule_radii, points, np.zeros(n), PairDistances.allocate(n, K))
    out[:] = pairs.closest_surface <= pad


@jit.kernel("void(float64[:, ::1], float64[:, :, ::1], float64[::1], float64[::1], boolean[::1])",
            reference=_robot_pixels_numpy)
def _robot_pixels(points, ends, capsule_radii, pad, out):
    """``out``: each point's surface distance to its closest capsule (the pair distances' own operations and
    their tie-break, :data:`vsrun.safety.distance.TIE_M`) within ``pad``; no normals, no closest points."""
    K = ends.shape[0]
    surface = np.empty(K)
    for m in range(points.shape[0]):
        c0, c1, c2 = points[m, 0], points[m, 1], points[m, 2]
        nearest = np.inf
        for k in range(K):
            a0, a1, a2 = ends[k, 0, 0], ends[k, 0, 1], ends[k, 0, 2]
            b0, b1, b2 = ends[k, 1, 0] - a0, ends[k, 1, 1] - a1, ends[k, 1, 2] - a2
            t = ((c0 - a0) * b0 + (c1 - a1) * b1 + (c2 - a2) * b2) / (b0 * b0 + b1 * b1 + b2 * b2)
            t = min(max(t, 0.0), 1.0)
            d0, d1, d2 = t * b0 + a0 - c0, t * b1 + a1 - c1, t * b2 + a2 - c2
            surface[k] = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - capsule_radii[k] - 0.0
            nearest = min(nearest, surface[k])
        best = 0
        while surface[best] > nearest + TIE_M:
            best += 1
        out[m] = surface[best] <= pad[m]


def shadows(origin: np.ndarray, directions: np.ndarray, near: np.ndarray, far: float,
            pixel_angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The shadow capsules of obstacle pixels: axes (n, 2, 3) from range ``near`` (n,) along the unit rays
    ``directions`` (n, 3) to ``far`` (or ``near`` where that is farther), radius the frustum's at that far end
    (n,)."""
    far_end = np.maximum(near, far)
    axes = np.empty((near.shape[0], 2, 3))
    axes[:, 0] = origin + directions * near[:, None]
    axes[:, 1] = origin + directions * far_end[:, None]
    return axes, far_end * np.tan(pixel_angle)


def closest_shadows(ends: np.ndarray, capsule_radii: np.ndarray, axes: np.ndarray,
                    radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every robot capsule, the shadow closest to it and that surface distance: indices (K,) into ``axes``
    (n, 2, 3) and distances (K,), (−1, inf) without shadows."""
    K = len(capsule_radii)
    n = axes.shape[0]
    if n == 0:
        return np.full(K, -1, dtype=np.int64), np.full(K, np.inf)
    surface = np.empty((n, K))
    surface_distances(ends, capsule_radii, axes, radii, surface)
    index = surface.argmin(axis=0)
    return index, surface[index, np.arange(K)]
