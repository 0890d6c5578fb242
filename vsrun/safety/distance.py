"""Closest points between the robot's capsules and spherical obstacles (the inputs of eqs. 20–22).

For every obstacle the closest robot capsule (arm links and camera body) is found by vectorised
segment–point distances; the result carries the control point P on the robot surface, the obstacle
centre O, the unit repulsion direction D (from O towards P, eq. 21), the surface-to-surface distance
‖D(P, O)‖ used by ν (eq. 20), and the translational Jacobian J_P of P (eq. 22).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Proximity", "KinematicModel", "closest_points"]


class KinematicModel(Protocol):
    """What :func:`closest_points` needs of a robot (RobotModel or CameraRobot, after ``update``)."""

    capsule_radii: np.ndarray
    capsule_link: np.ndarray

    def capsules(self, out: np.ndarray | None = None) -> np.ndarray: ...

    def point_jacobian(self, capsule_index: int, p_world: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray: ...


@dataclass(slots=True)
class Proximity:
    """The closest robot point to one obstacle."""

    distance: float  # m, surface to surface (negative when they overlap)
    P: np.ndarray  # (3,) closest point on the robot surface (the control point)
    O: np.ndarray  # (3,) obstacle centre
    D: np.ndarray  # (3,) unit vector from the obstacle towards P
    capsule: int  # index into the robot's capsules
    link: int  # robot link carrying P (1..7 arm links, 8 = camera body)
    J_P: np.ndarray | None  # (3, nq) translational Jacobian of P, eq. (22); None when not asked for


def closest_points(robot: KinematicModel, centers: np.ndarray, radii: np.ndarray,
                   jacobians: bool = True) -> list[Proximity]:
    """One :class:`Proximity` per obstacle (sphere ``centers[m]``, ``radii[m]``), against every capsule.

    ``jacobians=False`` leaves J_P None, for callers that need it for a few obstacles only (the control
    loop: those within the repulsion's reach), computed as ``robot.point_jacobian(p.capsule, p.P)``.
    """
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    if len(centers) == 0:
        return []
    ends = robot.capsules()  # (K, 2, 3)
    a = ends[:, 0]  # (K, 3)
    ab = ends[:, 1] - a  # (K, 3)
    capsule_radii = robot.capsule_radii
    # parameter of the projection of every centre on every segment, clamped to the segment: (M, K)
    ap = centers[:, None, :] - a  # (M, K, 3)
    t = (ap * ab).sum(axis=2)
    t /= (ab * ab).sum(axis=1)
    np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # clip, at a third of np.clip's cost on small arrays
    on_axis = t[..., None] * ab  # (M, K, 3): a + t ab, from a
    on_axis += a
    delta = on_axis - centers[:, None, :]  # from the centre towards the segment
    axis_dist = np.sqrt((delta * delta).sum(axis=2))
    surface = axis_dist - capsule_radii
    surface -= np.asarray(radii, dtype=float).reshape(-1, 1)
    best = surface.argmin(axis=1).tolist()
    result = []
    for m, k in enumerate(best):
        norm = float(axis_dist[m, k])
        if norm > 1e-12:
            D = delta[m, k] / norm
        else:  # centre on the capsule axis: any normal of the segment is a valid direction
            helper = [1.0, 0.0, 0.0] if abs(ab[k, 0]) < 0.9 * np.linalg.norm(ab[k]) else [0.0, 1.0, 0.0]
            D = np.cross(ab[k], helper)
            D /= np.linalg.norm(D)
        P = on_axis[m, k] - capsule_radii[k] * D
        result.append(Proximity(
            distance=float(surface[m, k]), P=P, O=centers[m].copy(), D=D, capsule=k,
            link=int(robot.capsule_link[k]), J_P=robot.point_jacobian(k, P) if jacobians else None,
        ))
    return result
