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

from vsrun import jit

__all__ = ["TIE_M", "Proximity", "PairDistances", "KinematicModel", "pair_distances", "pair_distances_numpy",
           "closest_points", "segment_pair_distances", "segment_pair_distances_numpy", "segment_params",
           "closest_capsule"]

# Capsules whose distances differ by at most this are tied; the lower index wins. Adjacent capsules share
# their joint end, so while the obstacle is nearest that joint both distances are equal up to rounding,
# and a strict minimum would pick the link by the last bits (another CPU's SIMD kernels, the compiled
# path) and switch J_P (eq. 22) between two links: a whole control step later in case 1. 1e-12 m is
# far above rounding (1e-17 m at these distances) and far below any geometric difference.
TIE_M = 1e-12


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
    link: int  # robot link carrying P (1..nq arm links, nq + 1 = camera body)
    J_P: np.ndarray | None  # (3, nq) translational Jacobian of P, eq. (22); None when not asked for


@dataclass(slots=True)
class PairDistances:
    """Every obstacle × capsule pair of one step: M obstacles (rows) × K capsules (columns), and per obstacle
    its closest capsule (the lowest index within :data:`TIE_M` of the minimum)."""

    surface: np.ndarray  # (M, K) m, surface-to-surface distance (negative when they overlap)
    normal: np.ndarray  # (M, K, 3) unit vector from the obstacle centre towards the closest point
    point: np.ndarray  # (M, K, 3) closest point on the capsule surface
    closest: np.ndarray  # (M,) int, index of the closest capsule
    closest_surface: np.ndarray  # (M,) its surface distance, ‖D(P, O)‖ of eq. (20)
    closest_normal: np.ndarray  # (M, 3) its normal, D of eq. (21)

    @classmethod
    def allocate(cls, n_obstacles: int, n_capsules: int) -> PairDistances:
        M, K = n_obstacles, n_capsules
        return cls(surface=np.full((M, K), np.inf), normal=np.zeros((M, K, 3)), point=np.zeros((M, K, 3)),
                   closest=np.zeros(M, dtype=np.int64), closest_surface=np.full(M, np.inf),
                   closest_normal=np.zeros((M, 3)))


def pair_distances(ends: np.ndarray, capsule_radii: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                   out: PairDistances | None = None) -> PairDistances:
    """Distances, normals D (eq. 21) and closest points of every sphere ``centers[m]`` (radius ``radii[m]``)
    against every capsule (``ends`` (K, 2, 3), ``capsule_radii`` (K,)), vectorised over all pairs, and the
    closest capsule of every sphere.

    ``out`` (from :meth:`PairDistances.allocate`) is filled in place and returned.
    """
    M, K = centers.shape[0], ends.shape[0]
    if out is None:
        out = PairDistances.allocate(M, K)
    if M == 0:
        return out
    if _pair_distances(ends, capsule_radii, centers, radii, out.surface, out.normal, out.point, out.closest,
                       out.closest_surface, out.closest_normal):
        return out
    return pair_distances_numpy(ends, capsule_radii, centers, radii, out)  # the numpy path picks the normal


def pair_distances_numpy(ends: np.ndarray, capsule_radii: np.ndarray, centers: np.ndarray, radii: np.ndarray,
                         out: PairDistances) -> PairDistances:
    """:func:`pair_distances` in numpy (the reference of its compiled kernel, and the VSRUN_JIT=0 path)."""
    a = ends[:, 0]  # (K, 3)
    ab = ends[:, 1] - a  # (K, 3)
    # parameter of the projection of every centre on every segment, clamped to the segment: (M, K)
    ap = centers[:, None, :] - a  # (M, K, 3)
    t = (ap * ab).sum(axis=2)
    t /= (ab * ab).sum(axis=1)
    np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # clip, at a third of np.clip's cost on small arrays
    on_axis = t[..., None] * ab  # (M, K, 3): a + t ab, from a
    on_axis += a
    np.subtract(on_axis, centers[:, None, :], out=out.normal)  # from the centre towards the segment
    return _surfaces(on_axis, ab, capsule_radii, radii, out)


def _surfaces(on_robot: np.ndarray, ab: np.ndarray, capsule_radii: np.ndarray, radii: np.ndarray,
              out: PairDistances) -> PairDistances:
    """The rest of both numpy paths, from the closest points ``on_robot`` (M, K, 3) of the robot's axes (``ab``
    (K, 3)) and ``out.normal`` holding the vectors from the obstacles' closest points to them: the surface
    distances, unit normals D (eq. 21), the robot's surface points and the closest capsule per obstacle."""
    delta = out.normal
    axis_dist = np.sqrt((delta * delta).sum(axis=2))
    np.subtract(axis_dist, capsule_radii, out=out.surface)
    out.surface -= radii.reshape(-1, 1)
    degenerate = axis_dist <= 1e-12
    np.maximum(axis_dist, 1e-12, out=axis_dist)
    delta /= axis_dist[..., None]
    if degenerate.any():  # the obstacle's axis meets the capsule's: any normal of the segment is a valid direction
        for m, k in zip(*degenerate.nonzero(), strict=True):
            helper = [1.0, 0.0, 0.0] if abs(ab[k, 0]) < 0.9 * np.linalg.norm(ab[k]) else [0.0, 1.0, 0.0]
            n = np.cross(ab[k], helper)
            out.normal[m, k] = n / np.linalg.norm(n)
    np.multiply(out.normal, capsule_radii[:, None], out=out.point)
    np.subtract(on_robot, out.point, out=out.point)
    nearest = out.surface.min(axis=1, keepdims=True)
    nearest += TIE_M
    (out.surface <= nearest).argmax(axis=1, out=out.closest)  # the first True: the lowest tied index
    rows = np.arange(out.surface.shape[0])
    out.closest_surface[:] = out.surface[rows, out.closest]
    out.closest_normal[:] = out.normal[rows, out.closest]
    return out


def _pair_distances_numpy(ends, capsule_radii, centers, radii, surface, normal, point, closest, closest_surface,
                          closest_normal):
    """The reference of :func:`_pair_distances`: :func:`pair_distances_numpy` into the given arrays; True."""
    pair_distances_numpy(ends, capsule_radii, centers, radii,
                         PairDistances(surface, normal, point, closest, closest_surface, closest_normal))
    return True


@jit.helper
def segment_params(a, b, c, e, f):
    """(s, t): the parameters of the closest points of two segments p1 + s d1 and p2 + t d2, each clamped to
    [0, 1], from a = d1·d1 (> 0), b = d1·d2, c = d1·r, e = d2·d2 and f = d2·r, r = p1 − p2 (Ericson, Real-Time
    Collision Detection, 5.1.9; a second segment of length 0 is a point). Called by the compiled kernels, the
    scalar form of :func:`segment_pair_distances_numpy`'s."""
    denom = a * e - b * b
    if e <= 1e-18:
        s = -c / a
    elif denom > 1e-18 * a * e:
        s = (b * f - c * e) / denom
    else:
        s = 0.0
    s = min(max(s, 0.0), 1.0)
    t = 0.0 if e <= 1e-18 else (b * s + f) / e
    if t < 0.0:
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / a, 0.0), 1.0)
    return s, min(max(t, 0.0), 1.0)


@jit.helper
def closest_capsule(m, K, surface, normal, closest, closest_surface, closest_normal):
    """Obstacle ``m``'s closest of the first ``K`` capsules into ``closest``, ``closest_surface`` and
    ``closest_normal``: the lowest index within :data:`TIE_M` of the least surface distance, as the numpy path
    picks it (for the kernels)."""
    nearest = surface[m, 0]
    for k in range(1, K):
        nearest = min(nearest, surface[m, k])
    best = 0
    while surface[m, best] > nearest + TIE_M:
        best += 1
    closest[m] = best
    closest_surface[m] = surface[m, best]
    for i in range(3):
        closest_normal[m, i] = normal[m, best, i]


@jit.kernel("boolean(float64[:, :, ::1], float64[::1], float64[:, ::1], float64[::1], float64[:, ::1], "
            "float64[:, :, ::1], float64[:, :, ::1], int64[::1], float64[::1], float64[:, ::1])",
            reference=_pair_distances_numpy)
def _pair_distances(ends, capsule_radii, centers, radii, surface, normal, point, closest, closest_surface,
                    closest_normal):
    """:func:`pair_distances` in loops over the pairs (vsrun.jit; tests/test_distance.py checks it equal);
    False, with the outputs partly written, when a centre lies on a capsule axis (left to the numpy path)."""
    for k in range(ends.shape[0]):
        a0, a1, a2 = ends[k, 0, 0], ends[k, 0, 1], ends[k, 0, 2]
        b0, b1, b2 = ends[k, 1, 0] - a0, ends[k, 1, 1] - a1, ends[k, 1, 2] - a2
        bb = b0 * b0 + b1 * b1 + b2 * b2
        r = capsule_radii[k]
        for m in range(centers.shape[0]):
            c0, c1, c2 = centers[m, 0], centers[m, 1], centers[m, 2]
            t = ((c0 - a0) * b0 + (c1 - a1) * b1 + (c2 - a2) * b2) / bb
            t = min(max(t, 0.0), 1.0)
            p0, p1, p2 = t * b0 + a0, t * b1 + a1, t * b2 + a2  # closest point on the axis
            d0, d1, d2 = p0 - c0, p1 - c1, p2 - c2
            axis_dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if axis_dist <= 1e-12:
                return False
            surface[m, k] = axis_dist - r - radii[m]
            n0, n1, n2 = d0 / axis_dist, d1 / axis_dist, d2 / axis_dist
            normal[m, k, 0], normal[m, k, 1], normal[m, k, 2] = n0, n1, n2
            point[m, k, 0], point[m, k, 1], point[m, k, 2] = p0 - n0 * r, p1 - n1 * r, p2 - n2 * r
    for m in range(centers.shape[0]):
        closest_capsule(m, ends.shape[0], surface, normal, closest, closest_surface, closest_normal)
    return True


def closest_points(robot: KinematicModel, centers: np.ndarray, radii: np.ndarray,
                   jacobians: bool = True) -> list[Proximity]:
    """One :class:`Proximity` per obstacle (sphere ``centers[m]``, ``radii[m]``): its closest capsule.

    ``jacobians=False`` leaves J_P None, for callers that need it for a few obstacles only, computed as
    ``robot.point_jacobian(p.capsule, p.P)``.
    """
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    pairs = pair_distances(robot.capsules(), robot.capsule_radii, centers, np.asarray(radii, dtype=float))
    result = []
    for m, k in enumerate(pairs.closest.tolist() if len(centers) else []):
        P = pairs.point[m, k].copy()
        result.append(Proximity(
            distance=float(pairs.surface[m, k]), P=P, O=centers[m].copy(), D=pairs.normal[m, k].copy(),
            capsule=k, link=int(robot.capsule_link[k]), J_P=robot.point_jacobian(k, P) if jacobians else None,
        ))
    return result


def segment_pair_distances(ends: np.ndarray, capsule_radii: np.ndarray, segments: np.ndarray, radii: np.ndarray,
                           out: PairDistances, axis_point: np.ndarray, axis_param: np.ndarray) -> PairDistances:
    """:func:`pair_distances` for capsule obstacles: ``segments`` (M, 2, 3) with ``radii`` (M,), a sphere being a
    segment of zero length. The closest points of every pair of axes (robot capsule k, obstacle m) by the
    clamped segment–segment solution (Ericson, Real-Time Collision Detection, 5.1.9); D (eq. 21) points from the
    obstacle's axis point towards the robot's.

    Also fills ``axis_point`` (M, K, 3), the closest point on obstacle m's axis, and ``axis_param`` (M, K), its
    parameter along the segment (0 at the first end), from which the obstacle's velocity there follows."""
    if segments.shape[0] and _segment_pair_distances(ends, capsule_radii, segments, radii, out.surface, out.normal,
                                                     out.point, out.closest, out.closest_surface, out.closest_normal,
                                                     axis_point, axis_param):
        return out
    return segment_pair_distances_numpy(ends, capsule_radii, segments, radii, out, axis_point, axis_param)


def segment_pair_distances_numpy(ends: np.ndarray, capsule_radii: np.ndarray, segments: np.ndarray,
                                 radii: np.ndarray, out: PairDistances, axis_point: np.ndarray,
                                 axis_param: np.ndarray) -> PairDistances:
    """:func:`segment_pair_distances` vectorised over all pairs in numpy (the reference of its compiled kernel, and
    the path of the pairs whose axes meet)."""
    p1, d1 = ends[None, :, 0], (ends[:, 1] - ends[:, 0])[None]  # robot axes (1, K, 3)
    p2, d2 = segments[:, None, 0], (segments[:, 1] - segments[:, 0])[:, None]  # obstacle axes (M, 1, 3)
    r = p1 - p2  # (M, K, 3)
    a = (d1 * d1).sum(-1)  # (1, K), > 0: robot capsules have a length
    e = (d2 * d2).sum(-1)  # (M, 1), 0 for a sphere
    f = (d2 * r).sum(-1)
    c = (d1 * r).sum(-1)
    b = (d1 * d2).sum(-1)
    denom = a * e - b * b
    point_like = e <= 1e-18
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(point_like, -c / a, np.where(denom > 1e-18 * a * e, (b * f - c * e) / denom, 0.0))
        s = np.clip(s, 0.0, 1.0)
        t = np.where(point_like, 0.0, (b * s + f) / np.where(point_like, 1.0, e))
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    on_robot = p1 + s[..., None] * d1  # (M, K, 3)
    np.add(p2, t[..., None] * d2, out=axis_point)
    axis_param[:] = t
    np.subtract(on_robot, axis_point, out=out.normal)
    return _surfaces(on_robot, d1[0], capsule_radii, radii, out)


def _segment_pair_distances_numpy(ends, capsule_radii, segments, radii, surface, normal, point, closest,
                                  closest_surface, closest_normal, axis_point, axis_param):
    """The reference of :func:`_segment_pair_distances`: :func:`segment_pair_distances_numpy` into the given
    arrays; True."""
    segment_pair_distances_numpy(ends, capsule_radii, segments, radii,
                                 PairDistances(surface, normal, point, closest, closest_surface, closest_normal),
                                 axis_point, axis_param)
    return True


# the segments may be read-only (World's view of the true arms' axes); writable arrays match that type too
@jit.kernel("boolean(float64[:, :, ::1], float64[::1], Array(float64, 3, 'C', readonly=True), float64[::1], "
            "float64[:, ::1], float64[:, :, ::1], float64[:, :, ::1], int64[::1], float64[::1], float64[:, ::1], "
            "float64[:, :, ::1], float64[:, ::1])", reference=_segment_pair_distances_numpy)
def _segment_pair_distances(ends, capsule_radii, segments, radii, surface, normal, point, closest, closest_surface,
                            closest_normal, axis_point, axis_param):
    """:func:`segment_pair_distances` in loops over the pairs, operation for operation the numpy path's (the same
    values to the bit: the sums of three terms from the left, as numpy reduces them); False, with the outputs
    partly written, when two axes meet (left to the numpy path, which picks the normal)."""
    M, K = segments.shape[0], ends.shape[0]
    for m in range(M):
        q0, q1, q2 = segments[m, 0, 0], segments[m, 0, 1], segments[m, 0, 2]
        e0, e1, e2 = segments[m, 1, 0] - q0, segments[m, 1, 1] - q1, segments[m, 1, 2] - q2  # d2
        e = e0 * e0 + e1 * e1 + e2 * e2
        for k in range(K):
            p0, p1, p2 = ends[k, 0, 0], ends[k, 0, 1], ends[k, 0, 2]
            u0, u1, u2 = ends[k, 1, 0] - p0, ends[k, 1, 1] - p1, ends[k, 1, 2] - p2  # d1
            r0, r1, r2 = p0 - q0, p1 - q1, p2 - q2
            a = u0 * u0 + u1 * u1 + u2 * u2
            f = e0 * r0 + e1 * r1 + e2 * r2
            c = u0 * r0 + u1 * r1 + u2 * r2
            b = u0 * e0 + u1 * e1 + u2 * e2
            s, t = segment_params(a, b, c, e, f)
            o0, o1, o2 = p0 + s * u0, p1 + s * u1, p2 + s * u2  # on the robot's axis
            x0, x1, x2 = q0 + t * e0, q1 + t * e1, q2 + t * e2  # on the obstacle's
            axis_point[m, k, 0], axis_point[m, k, 1], axis_point[m, k, 2] = x0, x1, x2
            axis_param[m, k] = t
            d0, d1, d2 = o0 - x0, o1 - x1, o2 - x2
            axis_dist = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if axis_dist <= 1e-12:
                return False
            rk = capsule_radii[k]
            surface[m, k] = axis_dist - rk - radii[m]
            n0, n1, n2 = d0 / axis_dist, d1 / axis_dist, d2 / axis_dist
            normal[m, k, 0], normal[m, k, 1], normal[m, k, 2] = n0, n1, n2
            point[m, k, 0], point[m, k, 1], point[m, k, 2] = o0 - n0 * rk, o1 - n1 * rk, o2 - n2 * rk
        closest_capsule(m, K, surface, normal, closest, closest_surface, closest_normal)
    return True
