"""The environment the robot must not touch, read from the compiled MuJoCo scene: every collidable geom
of the world body (plane or box: the floor, the table), as boxes, and capsule–box distances.

A plane is the box of infinite footprint under it (depth ``PLANE_DEPTH``). Obstacles (mocap bodies) and
the target (non-colliding) are not part of the environment.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from vsrun import jit

__all__ = ["PLANE_DEPTH", "Box", "BoxDistances", "environment_boxes", "capsule_box_distances",
           "capsule_box_distances_numpy"]

PLANE_DEPTH = 10.0  # m, depth of the box that stands for a plane


@dataclass(frozen=True, slots=True)
class Box:
    """An oriented box: centre, rotation (columns: box axes in the world), half sizes (``inf`` allowed)."""

    name: str
    center: np.ndarray  # (3,)
    R: np.ndarray  # (3, 3)
    half: np.ndarray  # (3,)

    @property
    def quaternion_xyzw(self) -> np.ndarray:
        """The orientation as a unit quaternion (x, y, z, w)."""
        wxyz = np.zeros(4)
        mujoco.mju_mat2Quat(wxyz, self.R.ravel())
        return np.roll(wxyz, -1)


def environment_boxes(model: mujoco.MjModel) -> list[Box]:
    """The collidable plane and box geoms of the world body. World-body geoms are static: their pose is
    the model's ``geom_pos``/``geom_quat``."""
    boxes = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != 0 or (model.geom_contype[g] | model.geom_conaffinity[g]) == 0:
            continue
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.geom_quat[g])
        R = R.reshape(3, 3)
        pos = model.geom_pos[g].copy()
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_PLANE:
            half = np.array([np.inf, np.inf, PLANE_DEPTH])
            boxes.append(Box(model.geom(g).name, pos - PLANE_DEPTH * R[:, 2], R, half))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append(Box(model.geom(g).name, pos, R, model.geom_size[g].copy()))
    return boxes


def capsule_box_distances(ends: np.ndarray, capsule_radii: np.ndarray, box: Box,
                          reach: float = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`capsule_box_distances_numpy` (below), through the compiled kernel when there is one."""
    out = BoxDistances([box], np.shape(ends)[0])
    out.update(ends, capsule_radii, reach)
    return out.distance[0], out.normal[0], out.point[0]


def capsule_box_distances_numpy(ends: np.ndarray, capsule_radii: np.ndarray, box: Box,
                                reach: float = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per capsule (``ends`` (K, 2, 3)): the surface distance to ``box`` (K,), the unit normal from the box
    towards the capsule (K, 3) and the closest point on the capsule axis (K, 3). Capsules certainly
    farther than ``reach`` get ``inf`` (a bound from the axis midpoint, before the exact computation).

    Exact: along the axis p(t) = a + t (b − a), the squared distance to the box is piecewise quadratic in
    t, with breaks where a coordinate crosses a face; its minimum is a break, an end, or the stationary
    point of one piece. An axis through the box gives −radius and the box's own z axis as the normal.
    """
    K = ends.shape[0]
    dist, normal, point = np.full(K, np.inf), np.zeros((K, 3)), np.zeros((K, 3))
    a = (ends[:, 0] - box.center) @ box.R  # box frame
    ab = (ends[:, 1] - box.center) @ box.R - a
    half = box.half
    if np.isinf(half[:2]).all():  # a plane: the closest point of a segment is one of its ends
        z = np.stack([a[:, 2], a[:, 2] + ab[:, 2]], axis=1)
        end = z.argmin(axis=1)
        rows = np.arange(K)
        dist[:] = z[rows, end] - half[2] - capsule_radii
        normal[:] = box.R[:, 2]
        point[:] = ends[rows, end]
        return dist, normal, point
    if np.isfinite(reach):
        mid = a + 0.5 * ab
        outside = np.maximum(np.abs(mid) - half, 0.0)
        bound = np.sqrt((outside * outside).sum(axis=1)) - 0.5 * np.sqrt((ab * ab).sum(axis=1)) - capsule_radii
        near = np.nonzero(bound < reach)[0]
        if near.size == 0:
            return dist, normal, point
        a, ab, radii = a[near], ab[near], capsule_radii[near]
    else:
        near, radii = slice(None), capsule_radii
    with np.errstate(divide="ignore", invalid="ignore"):
        breaks = np.concatenate([(half - a) / ab, (-half - a) / ab], axis=1)  # (K, 6); nan/±inf where ab = 0
    n = a.shape[0]
    T = np.sort(np.concatenate([np.zeros((n, 1)), np.ones((n, 1)), np.clip(breaks, 0.0, 1.0)], axis=1), axis=1)
    T[np.isnan(T)] = 0.0
    lo, hi = T[:, :-1], T[:, 1:]
    mid_t = 0.5 * (lo + hi)  # one point inside each piece fixes which faces are outside
    p_mid = a[:, None] + mid_t[..., None] * ab[:, None]
    target = np.clip(p_mid, -half, half)
    out = np.abs(p_mid) > half
    num = (out * (target - a[:, None]) * ab[:, None]).sum(axis=2)
    den = (out * ab[:, None] ** 2).sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(den > 1e-18, num / den, mid_t)
    candidates = np.concatenate([T, np.clip(stationary, lo, hi)], axis=1)  # (K, 15)
    p = a[:, None] + candidates[..., None] * ab[:, None]
    delta = p - np.clip(p, -half, half)
    gap2 = (delta * delta).sum(axis=2)
    best = gap2.argmin(axis=1)
    rows = np.arange(n)
    p, delta = p[rows, best], delta[rows, best]
    gap = np.sqrt(gap2[rows, best])
    nrm = np.empty_like(delta)
    inside = gap < 1e-12
    nrm[~inside] = delta[~inside] / gap[~inside, None]
    nrm[inside] = [0.0, 0.0, 1.0]
    dist[near], normal[near], point[near] = gap - radii, nrm @ box.R.T, p @ box.R.T + box.center
    return dist, normal, point


class BoxDistances:
    """Every capsule against every box of the environment, into buffers allocated once: ``distance``
    (B, K), ``normal`` and ``point`` (B, K, 3), as :func:`capsule_box_distances` gives them per box, and
    the pairs nearer than the reach."""

    def __init__(self, boxes: list[Box], n_capsules: int) -> None:
        self.boxes = boxes
        B = len(boxes)
        # the boxes stacked for the kernel: centres (B, 3), rotations (B, 3, 3), half sizes (B, 3)
        self._center = np.array([b.center for b in boxes], dtype=float).reshape(B, 3)
        self._R = np.array([b.R for b in boxes], dtype=float).reshape(B, 3, 3)
        self._half = np.array([b.half for b in boxes], dtype=float).reshape(B, 3)
        self.distance = np.full((B, n_capsules), np.inf)
        self.normal, self.point = np.zeros((B, n_capsules, 3)), np.zeros((B, n_capsules, 3))
        self._near = np.zeros((B * n_capsules, 2), dtype=np.int64)

    def update(self, ends: np.ndarray, capsule_radii: np.ndarray, reach: float = np.inf) -> list[list[int]]:
        """Fill the buffers; the pairs [box, capsule] nearer than ``reach``, box by box."""
        n = _capsule_boxes(ends, capsule_radii, self._center, self._R, self._half, reach, self.distance,
                           self.normal, self.point, self._near)
        return self._near[:n].tolist()


def _capsule_boxes_numpy(ends, capsule_radii, center, R, half, reach, distance, normal, point, near):
    """The reference of :func:`_capsule_boxes`: :func:`capsule_box_distances_numpy` box by box."""
    for b in range(center.shape[0]):
        distance[b], normal[b], point[b] = capsule_box_distances_numpy(ends, capsule_radii,
                                                                        Box("", center[b], R[b], half[b]), reach)
    pairs = np.argwhere(distance < reach)
    near[: len(pairs)] = pairs
    return len(pairs)


@jit.kernel("int64(float64[:, :, ::1], float64[::1], float64[:, ::1], float64[:, :, ::1], float64[:, ::1], float64, "
            "float64[:, ::1], float64[:, :, ::1], float64[:, :, ::1], int64[:, ::1])", reference=_capsule_boxes_numpy)
def _capsule_boxes(ends, capsule_radii, center, R, half, reach, distance, normal, point, near):
    """:func:`capsule_box_distances_numpy` in loops, for every box × capsule (the same candidates in the same
    order, so the same closest point; tests/test_environment.py checks it equal); the pairs nearer than
    ``reach`` into ``near``, their count returned."""
    count = 0
    a, ab, t = np.empty(3), np.empty(3), np.empty(8)
    p, best_p, best_delta = np.empty(3), np.empty(3), np.empty(3)
    for b in range(center.shape[0]):
        plane = np.isinf(half[b, 0]) and np.isinf(half[b, 1])
        for k in range(ends.shape[0]):
            r = capsule_radii[k]
            for i in range(3):  # both ends in the box frame: (e − c) R
                a[i] = ((ends[k, 0, 0] - center[b, 0]) * R[b, 0, i] + (ends[k, 0, 1] - center[b, 1]) * R[b, 1, i]
                        + (ends[k, 0, 2] - center[b, 2]) * R[b, 2, i])
                ab[i] = ((ends[k, 1, 0] - center[b, 0]) * R[b, 0, i] + (ends[k, 1, 1] - center[b, 1]) * R[b, 1, i]
                         + (ends[k, 1, 2] - center[b, 2]) * R[b, 2, i]) - a[i]
            if plane:  # the lower end of the segment
                z0, z1 = a[2], a[2] + ab[2]
                end = 0 if z0 <= z1 else 1
                distance[b, k] = (z1 if end else z0) - half[b, 2] - r
                for i in range(3):
                    normal[b, k, i] = R[b, i, 2]
                    point[b, k, i] = ends[k, end, i]
                if distance[b, k] < reach:
                    near[count, 0], near[count, 1] = b, k
                    count += 1
                continue
            if reach < np.inf:
                out2 = 0.0
                ab2 = 0.0
                for i in range(3):
                    o = max(abs(a[i] + 0.5 * ab[i]) - half[b, i], 0.0)
                    out2 += o * o
                    ab2 += ab[i] * ab[i]
                if not np.sqrt(out2) - 0.5 * np.sqrt(ab2) - r < reach:
                    distance[b, k] = np.inf
                    for i in range(3):
                        normal[b, k, i] = 0.0
                        point[b, k, i] = 0.0
                    continue
            # the breaks where a coordinate crosses a face, clipped to [0, 1], sorted with NaN last (np.sort)
            t[0], t[1] = 0.0, 1.0
            for i in range(3):
                t[2 + i] = (half[b, i] - a[i]) / ab[i]
                t[5 + i] = (-half[b, i] - a[i]) / ab[i]
            for j in range(2, 8):
                if not np.isnan(t[j]):
                    t[j] = min(max(t[j], 0.0), 1.0)
            for j in range(1, 8):  # insertion sort, NaN as the largest
                x = t[j]
                i = j - 1
                while i >= 0 and (np.isnan(t[i]) and not np.isnan(x) or t[i] > x):
                    t[i + 1] = t[i]
                    i -= 1
                t[i + 1] = x
            for j in range(8):
                if np.isnan(t[j]):
                    t[j] = 0.0
            best = np.inf
            for c in range(15):  # candidates: the 8 breaks, then the stationary point of each of the 7 pieces
                if c < 8:
                    s = t[c]
                else:
                    lo, hi = t[c - 8], t[c - 7]
                    mid = 0.5 * (lo + hi)  # a point inside the piece fixes which faces are outside
                    num = 0.0
                    den = 0.0
                    for i in range(3):
                        pm = a[i] + mid * ab[i]
                        if abs(pm) > half[b, i]:
                            num += (min(max(pm, -half[b, i]), half[b, i]) - a[i]) * ab[i]
                            den += ab[i] * ab[i]
                    s = num / den if den > 1e-18 else mid
                    s = min(max(s, lo), hi)
                gap2 = 0.0
                for i in range(3):
                    p[i] = a[i] + s * ab[i]
                    d = p[i] - min(max(p[i], -half[b, i]), half[b, i])
                    gap2 += d * d
                if gap2 < best:
                    best = gap2
                    for i in range(3):
                        best_p[i] = p[i]
                        best_delta[i] = p[i] - min(max(p[i], -half[b, i]), half[b, i])
            gap = np.sqrt(best)
            distance[b, k] = gap - r
            for i in range(3):  # back to the world frame; an axis through the box: the box's z axis
                if gap < 1e-12:
                    normal[b, k, i] = R[b, i, 2]
                else:
                    normal[b, k, i] = (best_delta[0] / gap * R[b, i, 0] + best_delta[1] / gap * R[b, i, 1]
                                       + best_delta[2] / gap * R[b, i, 2])
                point[b, k, i] = best_p[0] * R[b, i, 0] + best_p[1] * R[b, i, 1] + best_p[2] * R[b, i, 2] + center[b, i]
            if distance[b, k] < reach:
                near[count, 0], near[count, 1] = b, k
                count += 1
    return count
