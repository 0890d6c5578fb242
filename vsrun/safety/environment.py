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
_ITERATIONS = 12  # alternating projections segment ↔ box (convex sets: converges to the closest pair)


@dataclass(frozen=True, slots=True)
class Box:
    """An oriented box: centre, rotation (columns: box axes in the world), half sizes (``inf`` allowed)."""

    name: str
    center: np.ndarray  # (3,)
    R: np.ndarray  # (3, 3)
    half: np.ndarray  # (3,)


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

    The closest pair is found by alternating projections between the segment and the box (both convex);
    0 distance between axis and box (penetration deeper than the radius) gives −radius and an upward normal.
    """
    a = (ends[:, 0] - box.center) @ box.R  # box frame
    ab = (ends[:, 1] - box.center) @ box.R - a
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    t = np.full(a.shape[0], 0.5)
    for _ in range(_ITERATIONS):
        p = a + t[:, None] * ab
        b = np.clip(p, -box.half, box.half)
        t = np.clip(((b - a) * ab).sum(axis=1) / ab2, 0.0, 1.0)
    p = a + t[:, None] * ab
    b = np.clip(p, -box.half, box.half)
    delta = p - b
    gap = np.sqrt((delta * delta).sum(axis=1))
    normal = np.empty_like(delta)
    inside = gap < 1e-12
    normal[~inside] = delta[~inside] / gap[~inside, None]
    normal[inside] = [0.0, 0.0, 1.0]
    return gap - capsule_radii, normal @ box.R.T, p @ box.R.T + box.center
