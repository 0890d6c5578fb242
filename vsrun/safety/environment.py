"""The environment the robot must not touch, read from the compiled MuJoCo scene: every collidable geom
of the world body (plane or box: the floor, the table), as boxes, and capsule–box distances.

A plane is the box of infinite footprint under it (depth ``PLANE_DEPTH``). Obstacles (mocap bodies) and
the target (non-colliding) are not part of the environment.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

__all__ = ["PLANE_DEPTH", "Box", "environment_boxes", "capsule_box_distances"]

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
