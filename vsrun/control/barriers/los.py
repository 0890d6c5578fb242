"""Line-of-sight barriers, soft (``controller.barriers.los``): every obstacle within ``los_detect_m`` of the
camera–target cone, h = its distance to the cone − its radius − ``los_margin_m``.

The cone (the form of Robotics Toolbox's ``vision_collision_damper``, widened from a line to the target):
the axis X(u) = P + u (C − P), u ∈ [0, 1], from the target's centre P to the camera centre C, and around
it the spheres of radius ρ(u) = (1 − u) R, R the target's largest corner distance from P: the union
contains every line of sight from C to the target (at u the cone's cross-section is a disc of radius ρ(u)),
with a rounded base. For a point O, with L = |C − P|, t the axial and r the radial coordinate of O − P,

    g(O) = min_u |O − X(u)| − ρ(u),   u* = clamp(t − R r / √(L² − R²), 0, L) / L,             (LOS-1)

the stationary point of the convex function of u (g is the distance to the cone's surface; R < L).
For an obstacle segment O(v) = A + v (B − A) (a human-arm capsule axis; a sphere has A = B),
h = min_v g(O(v)) − r_obs − margin, convex in v (a partial minimum of a jointly convex function), by
golden-section search.

The target is fixed in the world and ρ does not depend on q; by the envelope theorem, with
n̂ = (X(u*) − O(v*)) / |X(u*) − O(v*)| (from the obstacle to the axis) and the camera's linear velocity
Ċ = R_wc J_v q̇ (J_v the first three rows of the camera-frame twist Jacobian J),

    ∂h/∂q = u* (R_wcᵀ n̂)ᵀ J_v,   ∂h/∂t = −n̂ᵀ ((1 − v*) v_A + v* v_B).                      (LOS-2)

The rows are in pixels, h̃ = k h with the constant k = ``los_px_per_m``, to share the soft rows' slack σ (px/s,
weight per px²) with the field of view: a row relaxed by σ relaxes the border rows by as much, so k is small
(100 px/m: 0.1 m/s of line of sight given up for 10 px/s of the border's) and the line of sight gives way first.
A k that grew as the camera nears the target (f_x / L) would let the camera keep h̃ by diving at the target.

Soft because a lost view can be regained: the obstacle barriers keep the robot safe, this one only steers the
camera's view around the obstacle when it can. It gives way to the field of view, whose rows share its slack:
no row while an image point is within ``los_fov_px`` of the image border (a relaxed line-of-sight row would
relax the border rows with it). The target's corners come from the step's image points and
depths, Z (x, y, 1) in the camera frame.
"""

from __future__ import annotations

import math

import numpy as np

from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState

__all__ = ["LosBarrier", "cone_distance", "los_distance"]

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_SEARCH_STEPS = 40  # golden-section steps along an obstacle segment: 0.618^40 of its length, below 1e-8


def cone_distance(O: np.ndarray, P: np.ndarray, C: np.ndarray, R: float) -> tuple[float, float, np.ndarray]:
    """(g, u*, X(u*) − O) of eq. (LOS-1): the distance of the point ``O`` to the cone of apex ``C`` around the
    axis from ``P`` with base radius ``R`` (R < |C − P|)."""
    a = C - P
    L2 = float(a @ a)
    L = math.sqrt(L2)
    w = O - P
    t = float(w @ a) / L
    r = math.sqrt(max(float(w @ w) - t * t, 0.0))
    u = min(max(t - R * r / math.sqrt(L2 - R * R), 0.0), L) / L
    diff = P + u * a - O
    return math.sqrt(float(diff @ diff)) - (1.0 - u) * R, u, diff


def los_distance(A: np.ndarray, B: np.ndarray, P: np.ndarray, C: np.ndarray,
                 R: float) -> tuple[float, float, float, np.ndarray]:
    """(min_v g, u*, v*, X(u*) − O(v*)) over the segment O(v) = A + v (B − A) (golden-section search on the
    convex g(O(v)); a point when A = B). The search runs on scalars: w = O(v) − P, w·a and |w|² are
    polynomials in v; the result is :func:`cone_distance` at v*."""
    AB = B - A
    AB2 = float(AB @ AB)
    if not AB2 > 0.0:
        g, u, diff = cone_distance(A, P, C, R)
        return g, u, 0.0, diff
    a, w0 = C - P, A - P
    L2 = float(a @ a)
    L, k = math.sqrt(L2), R / math.sqrt(L2 - R * R)
    wa, aba, ww, wab = float(w0 @ a), float(AB @ a), float(w0 @ w0), float(w0 @ AB)

    def g(v: float) -> float:  # eq. (LOS-1) at O(v)
        dot, norm2 = wa + v * aba, ww + v * (2.0 * wab + v * AB2)
        t = dot / L
        u = min(max(t - k * math.sqrt(max(norm2 - t * t, 0.0)), 0.0), L) / L
        return math.sqrt(max(u * (u * L2 - 2.0 * dot) + norm2, 0.0)) - (1.0 - u) * R

    lo, hi = 0.0, 1.0
    v1, v2 = hi - _GOLDEN, _GOLDEN
    g1, g2 = g(v1), g(v2)
    for _ in range(_SEARCH_STEPS):
        if g1 <= g2:
            hi, v2, g2 = v2, v1, g1
            v1 = hi - _GOLDEN * (hi - lo)
            g1 = g(v1)
        else:
            lo, v1, g1 = v1, v2, g2
            v2 = lo + _GOLDEN * (hi - lo)
            g2 = g(v2)
    v = min((0.0, 0.5 * (lo + hi), 1.0), key=g)  # the ends too: where the minimum sits at a kink
    dist, u, diff = cone_distance(A + v * AB, P, C, R)
    return dist, u, v, diff


@register
class LosBarrier(Barrier):
    name = "los"
    order = 3
    soft = True

    def __init__(self, params, ctx) -> None:
        self.params = p = params.barriers
        self.max_rows = ctx.n_obstacles if p.los else 0
        self.radii = np.asarray(ctx.obstacle_radii, dtype=float)
        self.capsules = ctx.capsule_obstacles
        self._T = np.eye(4)
        self._points = np.zeros((max(ctx.n_points, 1), 3))

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        if not self.max_rows or not state.fov_margin_px > self.params.los_fov_px or not np.isfinite(state.Z).all():
            return
        p, T, points = self.params, self._T, self._points
        state.robot.camera_pose(out=T)
        R_wc, C = T[:3, :3], T[:3, 3]
        # the target corners in the world, from their image points and depths (camera frame Z (x, y, 1))
        points[:, :2] = state.xy
        points[:, 2] = 1.0
        points *= state.Z[:, None]
        world = points @ R_wc.T + C
        P = world.mean(axis=0)
        R = math.sqrt(float(((world - P) ** 2).sum(axis=1).max()))
        if not R * R < float((C - P) @ (C - P)):  # the camera within the target's radius of its centre: no cone
            return
        k = p.los_px_per_m
        J_v = state.J[:3]
        mid, reach = 0.5 * (P + C), 0.5 * math.sqrt(float((C - P) @ (C - P))) + R  # a ball holding the cone
        for m in range(state.n_obstacles):
            if self.capsules:
                A, B = state.segments[m]
                vA, vB = state.segment_velocity[m]
            else:
                A = B = state.centers[m]
                vA = vB = state.obstacle_velocity[m]
            centre, half = 0.5 * (A + B), 0.5 * math.sqrt(float((B - A) @ (B - A)))
            gap = math.sqrt(float((centre - mid) @ (centre - mid))) - half - reach  # a lower bound of g
            if gap - float(self.radii[m]) - p.los_margin_m >= p.los_detect_m:  # no row whatever the search says
                continue
            g, u, v, diff = los_distance(A, B, P, C, R)
            h = g - float(self.radii[m]) - p.los_margin_m
            dist = math.sqrt(float(diff @ diff))
            if not (h < p.los_detect_m and dist > 1e-9):  # far, or the obstacle's axis on the cone's: no normal
                continue
            n = diff / dist
            rate = -float(n @ ((1.0 - v) * vA + v * vB))
            row = rows.append(k * h, k * rate, p.los_gamma)
            np.matmul(R_wc.T @ n, J_v, out=row)  # eq. (LOS-2)
            row *= k * u
