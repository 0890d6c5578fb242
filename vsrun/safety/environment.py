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
            boxes.append(Box(model.geom(g).name, pos - PLANE_DEPTH * R[:, 2], R, np.array([np.inf, np.inf, PLANE_DEPTH])))
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append(Box(model.geom(g).name, pos, R, model.geom_size[g].copy()))
    return boxes


def capsule_box_distances(ends: np.ndarray, capsule_radii: np.ndarray, box: Box) -> tuple[np.ndarray, np.ndarray,
                                                                                                np.ndarray]:
    """Per capsule (``ends`` (K, 2, 3)): the surface distance to ``box`` (K,), the unit normal from the box
    towards the capsule (K, 3) and the closest point on the capsule axis (K, 3).

    Exact: along the axis p(t) = a + t (b − a), the squared distance to the box is piecewise quadratic in
    t, with breaks where a coordinate crosses a face; its minimum is a break, an end, or the stationary
    point of one piece. An axis through the box gives −radius and the box's own z axis as the normal.
    """
    a = (ends[:, 0] - box.center) @ box.R  # box frame
    ab = (ends[:, 1] - box.center) @ box.R - a
    half = box.half
    with np.errstate(divide="ignore", invalid="ignore"):
        breaks = np.concatenate([(half - a) / ab, (-half - a) / ab], axis=1)  # (K, 6)
    breaks = np.nan_to_num(breaks, nan=0.0, posinf=1.0, neginf=0.0)
    K = a.shape[0]
    T = np.sort(np.concatenate([np.zeros((K, 1)), np.ones((K, 1)), np.clip(breaks, 0.0, 1.0)], axis=1), axis=1)
    lo, hi = T[:, :-1], T[:, 1:]
    mid = 0.5 * (lo + hi)  # (K, 7): one point inside each piece fixes which faces are outside
    p_mid = a[:, None] + mid[..., None] * ab[:, None]
    target = np.clip(p_mid, -half, half)
    out = np.abs(p_mid) > half
    num = (out * (target - a[:, None]) * ab[:, None]).sum(axis=2)
    den = (out * ab[:, None] ** 2).sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        stationary = np.where(den > 1e-18, num / den, mid)
    candidates = np.concatenate([T, np.clip(stationary, lo, hi)], axis=1)  # (K, 15)
    p = a[:, None] + candidates[..., None] * ab[:, None]
    delta = p - np.clip(p, -half, half)
    gap2 = (delta * delta).sum(axis=2)
    best = gap2.argmin(axis=1)
    rows = np.arange(K)
    p, delta = p[rows, best], delta[rows, best]
    gap = np.sqrt(gap2[rows, best])
    normal = np.empty_like(delta)
    inside = gap < 1e-12
    normal[~inside] = delta[~inside] / gap[~inside, None]
    normal[inside] = [0.0, 0.0, 1.0]
    return gap - capsule_radii, normal @ box.R.T, p @ box.R.T + box.center
