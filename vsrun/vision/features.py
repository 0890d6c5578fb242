"""Moment-based visual features, their 1×6 interaction rows, and the paper's feature sets.

Every row is analytic: ∂feature/∂μ · L_μ (chain rule through :mod:`vsrun.vision.moments`), never a
finite difference. Feature sets (section III.D, eq. 23):

- ``s``       = (x_m, y_m, μ02, μ20, p_x, p_y), kept s1 = first 4, variance at (2, 3) of s1;
- ``s_prime`` = (x_m, y_m, μ20 + μ02, s_x, s_y, α), kept s1 = first 3, variance at (2,);
- ``points``  = the stacked (x_k, y_k) of eq. (3); kept task (x_m, y_m, σ²_x, σ²_y) of eqs. (12)–(17),
  L1 = J_mv L_points, variance at (2, 3).

Deviations from the printed paper (docs/derivations.md; checked against eq. 30):

- I3 = μ20 + μ02 (Tahri & Chaumette 2005, ViSP) instead of the printed μ20 − μ02 of eq. (18); with the
  printed sign p_x = 1 at the goal of eq. (30) instead of 0.
- Eq. (19) p_y = a I2 / I3³ with a = μ20 + μ02 for discrete points (ViSP) where the paper writes m00;
  a = m00 for dense regions. The same ``a`` normalises K in s_x, s_y.
- Rows 4–5 of ``s_prime`` are the symmetric-object features s_x, s_y of Chaumette 2004 / Tahri &
  Chaumette 2005 (what eq. 30 shows), not the p_x, p_y printed in the definition of s'.
- The moments of ``s`` and ``s_prime`` are the unnormalised sums of eqs. (7)–(8) (eq. 30's 0.607 is
  μ20 + μ02 over 4 corners); only the ``points`` kept task uses the 1/N variance of eq. (14).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from vsrun import jit
from vsrun.errors import FeatureError
from vsrun.vision.camera import point_interaction_matrix
from vsrun.vision.moments import (
    Moments,
    check_depths,
    check_plane,
    check_points,
    plane_depths,
    point_moments,
    polygon_moments,
)

__all__ = [
    "FeatureValue",
    "FeatureSet",
    "FEATURE_SET_NAMES",
    "register_feature_set",
    "get_feature_set",
    "evaluate",
    "object_moments",
    "centroid",
    "second_moments",
    "area",
    "orientation",
    "invariants",
    "px_py",
    "sx_sy",
    "normaliser",
    "centroid_jacobian",
    "variance_jacobian",
    "variance_task",
]

# A feature block maps moments to (values (k,), rows (k, 6)).
Block = Callable[[Moments], tuple[np.ndarray, np.ndarray]]

_ORDER = 3  # features use moments of order ≤ 3 (dense rows internally need order 4)
_COLLINEAR_TOL = 1e-10  # det(μ2) / (μ20 + μ02)² below this: points on a line
_I1_TOL = 1e-8  # I1 / I3² below this: s_x, s_y undefined (square-like object)


@dataclass(frozen=True)
class FeatureValue:
    """Features s (n,) with interaction matrix L (n, 6) (eq. 2) and the kept partition s1, L1 (eq. 23)."""

    s: np.ndarray
    L: np.ndarray
    names: tuple[str, ...]
    s1: np.ndarray
    L1: np.ndarray
    names1: tuple[str, ...]


# ---------------------------------------------------------------------------------------------------
# feature blocks (values and analytic rows)


def centroid(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """(x_m, y_m) = (m10, m01)/m00, eq. (11); rows (L_m10 − x_m L_m00)/m00."""
    m00 = mom.m[0, 0]
    xy_m = mom.m[[1, 0], [0, 1]] / m00
    rows = (mom.L_m[[1, 0], [0, 1]] - xy_m[:, None] * mom.L_m[0, 0]) / m00
    return xy_m, rows


def second_moments(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """(μ02, μ20), eqs. (6), (8) — the order of ``s``."""
    return mom.mu[[0, 2], [2, 0]], mom.L_mu[[0, 2], [2, 0]]


@lru_cache(maxsize=8)
def _basis_map(order: int) -> np.ndarray:
    """Constant linear map from the flattened μ to (c1, s1, c2, s2, I3) =
    (μ20 − μ02, 2μ11, μ03 − 3μ21, μ30 − 3μ12, μ20 + μ02) (Tahri & Chaumette 2005)."""
    n = order + 1
    W = np.zeros((5, n, n))
    W[0, 2, 0], W[0, 0, 2] = 1.0, -1.0
    W[1, 1, 1] = 2.0
    W[2, 0, 3], W[2, 2, 1] = 1.0, -3.0
    W[3, 3, 0], W[3, 1, 2] = 1.0, -3.0
    W[4, 2, 0], W[4, 0, 2] = 1.0, 1.0
    return W.reshape(5, n * n)


def _basis(mom: Moments) -> tuple[list[float], np.ndarray]:
    """Values (c1, s1, c2, s2, I3, a) as floats and their rows (6, 6), by one matrix product.

    Every invariant-based feature is a scalar function of these six, so its row is (∂f/∂q) · R: the
    chain rule of eq. (10) at the cost of one 1×6 by 6×6 product. ``a`` is :func:`normaliser`'s."""
    n = mom.order + 1
    W = _basis_map(mom.order)
    R = np.empty((6, 6))
    np.matmul(W, mom.L_mu.reshape(n * n, 6), out=R[:5])
    q = (W @ mom.mu.reshape(n * n)).tolist()
    if mom.discrete:
        R[5] = R[4]
        q.append(q[4])
    else:
        R[5] = mom.L_m[0, 0]
        q.append(float(mom.m[0, 0]))
    return q, R


def _check_not_collinear(mu20: float, mu11: float, mu02: float) -> None:
    spread = mu20 + mu02
    if mu20 * mu02 - mu11 * mu11 <= _COLLINEAR_TOL * spread * spread:
        raise FeatureError("points are collinear or coincident (second-order moments singular)")


def area(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """a = μ20 + μ02, the third feature of ``s_prime`` (0.607 in eq. 30)."""
    return np.array([mom.mu[2, 0] + mom.mu[0, 2]]), (mom.L_mu[2, 0] + mom.L_mu[0, 2])[None, :]


def normaliser(mom: Moments) -> tuple[float, np.ndarray]:
    """``a`` of eq. (19) and of K in s_x, s_y: μ20 + μ02 for discrete points (ViSP), m00 for dense."""
    q, R = _basis(mom)
    return q[5], R[5]


def _orientation_of(q):
    """α and ∂α/∂(c1, s1, c2, s2, I3, a) from the basis values ``q`` of :func:`_basis` (tuples: numba
    compiles this same function inside :func:`_moment_features`)."""
    c1, s1 = q[0], q[1]
    k = 0.5 / (c1 * c1 + s1 * s1)
    return (0.5 * math.atan2(s1, c1),), ((-k * s1, k * c1, 0.0, 0.0, 0.0, 0.0),)


def orientation(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """α = ½ atan2(2μ11, μ20 − μ02) (section II.B); dα = ½ (c1 ds1 − s1 dc1)/(c1² + s1²)."""
    q, R = _basis(mom)
    v, G = _orientation_of(q)
    return np.array(v), np.array(G) @ R


def invariants(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """(I1, I2, I3) of eq. (18) with I3 = μ20 + μ02 (Tahri & Chaumette 2005; the paper prints μ20 − μ02)."""
    (c1, s1, c2, s2, I3, _), R = _basis(mom)
    G = np.array(
        [
            [2 * c1, 2 * s1, 0.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 2 * c2, 2 * s2, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        ]
    )
    return np.array([c1 * c1 + s1 * s1, c2 * c2 + s2 * s2, I3]), G @ R


def _px_py_of(q):
    """(p_x, p_y) and their gradients over (c1, s1, c2, s2, I3, a) (tuples, also compiled by numba)."""
    c1, s1, c2, s2, I3, a = q
    I1, I2 = c1 * c1 + s1 * s1, c2 * c2 + s2 * s2
    i2, i3 = 1.0 / I3**2, 1.0 / I3**3
    px, py = I1 * i2, a * I2 * i3
    G = (
        (2 * c1 * i2, 2 * s1 * i2, 0.0, 0.0, -2.0 * px / I3, 0.0),
        (0.0, 0.0, 2 * a * c2 * i3, 2 * a * s2 * i3, -3.0 * py / I3, I2 * i3),
    )
    return (px, py), G


def px_py(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """p_x = I1/I3², p_y = a I2/I3³, eq. (19) (a: see :func:`normaliser`)."""
    q, R = _basis(mom)
    v, G = _px_py_of(q)
    return np.array(v), np.array(G) @ R


def _sx_sy_of(q):
    """(s_x, s_y) and their gradients over (c1, s1, c2, s2, I3, a); FeatureError when I1 ≈ 0 (tuples,
    also compiled by numba)."""
    c1, s1, c2, s2, I3, a = q
    I1 = c1 * c1 + s1 * s1
    if I1 <= _I1_TOL * I3 * I3:
        raise FeatureError(
            "s_x, s_y undefined: I1 = (mu20 - mu02)^2 + 4 mu11^2 ~ 0 (square-like object); use set 's'"
        )
    c3, s3 = c1 * c1 - s1 * s1, 2.0 * s1 * c1
    K = I1 * I3**1.5 / math.sqrt(a)
    sx = (c2 * c3 + s2 * s3) / K
    sy = (s2 * c3 - c2 * s3) / K
    # d ln K = dI1/I1 + 1.5 dI3/I3 − 0.5 da/a, with dI1 = 2 c1 dc1 + 2 s1 ds1.
    dlnK = (2 * c1 / I1, 2 * s1 / I1, 0.0, 0.0, 1.5 / I3, -0.5 / a)
    # ∂N/∂(c1, s1, c2, s2) of N_x = c2 c3 + s2 s3 and N_y = s2 c3 − c2 s3 (dc3 = 2c1 dc1 − 2s1 ds1,
    # ds3 = 2s1 dc1 + 2c1 ds1).
    dNx = (2 * (c2 * c1 + s2 * s1), 2 * (s2 * c1 - c2 * s1), c3, s3, 0.0, 0.0)
    dNy = (2 * (s2 * c1 - c2 * s1), -2 * (s2 * s1 + c2 * c1), -s3, c3, 0.0, 0.0)
    G = (
        (dNx[0] / K - sx * dlnK[0], dNx[1] / K - sx * dlnK[1], dNx[2] / K - sx * dlnK[2],
         dNx[3] / K - sx * dlnK[3], dNx[4] / K - sx * dlnK[4], dNx[5] / K - sx * dlnK[5]),
        (dNy[0] / K - sy * dlnK[0], dNy[1] / K - sy * dlnK[1], dNy[2] / K - sy * dlnK[2],
         dNy[3] / K - sy * dlnK[3], dNy[4] / K - sy * dlnK[4], dNy[5] / K - sy * dlnK[5]),
    )
    return (sx, sy), G


def sx_sy(mom: Moments) -> tuple[np.ndarray, np.ndarray]:
    """Symmetric-object features of Chaumette 2004 / Tahri & Chaumette 2005 (rows 4–5 of eq. 30):
    c3 = c1² − s1², s3 = 2 s1 c1, K = I1 I3^(3/2) / sqrt(a),
    s_x = (c2 c3 + s2 s3)/K, s_y = (s2 c3 − c2 s3)/K.  Undefined when I1 ≈ 0 (e.g. a square)."""
    q, R = _basis(mom)
    v, G = _sx_sy_of(q)
    return np.array(v), np.array(G) @ R


_px_py_compiled = jit.helper(_px_py_of)
_sx_sy_compiled = jit.helper(_sx_sy_of)
_orientation_compiled = jit.helper(_orientation_of)


# The moment sets of discrete points compiled (vsrun.jit): one call from (points, depths) into (s, L), tested
# equal to the general path through Moments (tests/test_features_fast.py). The feature gradients are the
# functions above, compiled.


@jit.helper
def _valid_centroid(xy, Z):
    """The FeatureErrors of :func:`check_points` and :func:`check_depths` (shapes already known right), then
    the centroid (x_m, y_m) of eq. (11)."""
    n = xy.shape[0]
    for k in range(n):
        if not (math.isfinite(xy[k, 0]) and math.isfinite(xy[k, 1])):
            raise FeatureError("points contains NaN or inf")
    for k in range(n):
        if not math.isfinite(Z[k]):
            raise FeatureError("depths contains NaN or inf")
    for k in range(n):
        if not Z[k] > 0.0:
            raise FeatureError("depths must be strictly positive (object in front of the camera)")
    xm = 0.0
    ym = 0.0
    for k in range(n):
        xm += xy[k, 0]
        ym += xy[k, 1]
    return xm / n, ym / n


def _moment_features_numpy(feature_set, xy, Z, which, s, L):
    """The reference of :func:`_moment_features`: ``feature_set``'s :meth:`_MomentSet.evaluate_general` of the
    points with depths, into ``s`` and ``L``."""
    value = feature_set.evaluate_general(points=xy, depths=Z)
    s[:], L[:] = value.s, value.L


@jit.kernel("void(float64[:, ::1], float64[::1], int64, float64[::1], float64[:, ::1])",
            reference=_moment_features_numpy, context=True)
def _moment_features(xy, Z, which, s, L):
    """Set ``s`` (``which`` 0) or ``s_prime`` (1) of N ≥ 3 points with depths into ``s`` (6,) and ``L`` (6, 6),
    with the FeatureErrors of the general path: the centred moments of order ≤ 3 straight from the points,
    the basis (x_m, y_m, c1, s1, c2, s2, I3) with its rows, and L = G @ rows with G the gradients of the
    features over the basis (the functions above, compiled).

    The point-coordinate gradients of the basis are linear in (1, dx, dy, e20, e11, e02) per point, with
    dx = x_k − x_m, dy = y_k − y_m, e20 = dx² − μ20/N, e11 = dx dy − μ11/N, e02 = dy² − μ02/N
    (∂μ20/∂x_k = 2 dx, ∂μ21/∂x_k = 2 e11, ∂μ03/∂y_k = 3 e02, ...: Σ dx = Σ dy = 0 removes the centroid terms
    of order 2), so row r of the basis is Σ_k w_x[r] L_xk + w_y[r] L_yk, L_xk and L_yk the rows of eq. (3)."""
    xm, ym = _valid_centroid(xy, Z)
    n = xy.shape[0]
    mu20 = mu11 = mu02 = mu30 = mu21 = mu12 = mu03 = 0.0
    for k in range(n):
        dx, dy = xy[k, 0] - xm, xy[k, 1] - ym
        dx2, dxy, dy2 = dx * dx, dx * dy, dy * dy
        mu20 += dx2
        mu11 += dxy
        mu02 += dy2
        mu30 += dx * dx2
        mu21 += dx * dxy
        mu12 += dx * dy2
        mu03 += dy * dy2
    spread = mu20 + mu02
    if mu20 * mu02 - mu11 * mu11 <= _COLLINEAR_TOL * spread * spread:
        raise FeatureError("points are collinear or coincident (second-order moments singular)")
    # rows of the basis (x_m, y_m, c1, s1, c2, s2, I3): Σ_k w_x[r] L_xk + w_y[r] L_yk
    R = np.zeros((7, 6))
    inv_n = 1.0 / n
    for k in range(n):
        x, y = xy[k, 0], xy[k, 1]
        dx, dy = x - xm, y - ym
        e20, e11, e02 = dx * dx - mu20 * inv_n, dx * dy - mu11 * inv_n, dy * dy - mu02 * inv_n
        iz = 1.0 / Z[k]
        Lx = (-iz, 0.0, x * iz, x * y, x * -x - 1.0, y)  # eq. (3)
        Ly = (0.0, -iz, y * iz, y * y + 1.0, x * -y, -x)
        wx = (inv_n, 0.0, 2.0 * dx, 2.0 * dy, -6.0 * e11, 3.0 * e20 - 3.0 * e02, 2.0 * dx)
        wy = (0.0, inv_n, -2.0 * dy, 2.0 * dx, 3.0 * e02 - 3.0 * e20, -6.0 * e11, 2.0 * dy)
        for r in range(7):
            for c in range(6):
                R[r, c] += wx[r] * Lx[c] + wy[r] * Ly[c]
    c1, s1, c2, s2, I3 = mu20 - mu02, 2.0 * mu11, mu03 - 3.0 * mu21, mu30 - 3.0 * mu12, mu20 + mu02
    q = (c1, s1, c2, s2, I3, I3)
    G = np.zeros((6, 7))  # ∂features/∂basis
    s[0], s[1] = xm, ym
    G[0, 0] = G[1, 1] = 1.0
    if which == 0:
        (a, b), (ga, gb) = _px_py_compiled(q)
        s[2], s[3] = 0.5 * (I3 - c1), 0.5 * (I3 + c1)
        G[2, 2], G[2, 6], G[3, 2], G[3, 6] = -0.5, 0.5, 0.5, 0.5
    else:
        (a, b), (ga, gb) = _sx_sy_compiled(q)
        (alpha,), (g_alpha,) = _orientation_compiled(q)
        s[2], s[5] = I3, alpha
        G[2, 6] = 1.0
        for i in range(4):
            G[5, 2 + i] = g_alpha[i]
        G[5, 6] = g_alpha[4] + g_alpha[5]
    o = 4 if which == 0 else 3  # rows of (p_x, p_y) in s, of (s_x, s_y) in s_prime
    s[o], s[o + 1] = a, b
    for i in range(4):  # _on_basis: the normaliser a of discrete points is I3
        G[o, 2 + i], G[o + 1, 2 + i] = ga[i], gb[i]
    G[o, 6], G[o + 1, 6] = ga[4] + ga[5], gb[4] + gb[5]
    L[:, :] = 0.0
    for i in range(6):
        for r in range(7):
            g = G[i, r]
            if g != 0.0:
                for c in range(6):
                    L[i, c] += g * R[r, c]


def _kernel_points(points: object, depths: object) -> int:
    """N when ``points`` (N ≥ 3, 2) and ``depths`` (N,) have the shapes the kernels read, else 0: anything else
    goes through the numpy path, which also words the errors. Their dtype and layout are the kernels' own
    check (:func:`vsrun.jit.kernel`)."""
    shape = np.shape(points)
    if len(shape) == 2 and shape[1] == 2 and shape[0] >= 3 and np.shape(depths) == shape[:1]:
        return shape[0]
    return 0


_POINTS_COLLINEAR = "points are collinear or coincident (J_v of eq. 15 singular)"


def _point_features_numpy(feature_set, xy, Z, s, L, s1, L1):
    """The reference of :func:`_point_features`: ``feature_set``'s :meth:`_PointSet._evaluate_numpy` into the
    arrays."""
    value = feature_set._evaluate_numpy(xy, Z, None)
    s[:], L[:], s1[:], L1[:] = value.s, value.L, value.s1, value.L1


@jit.kernel("void(float64[:, ::1], float64[::1], float64[::1], float64[:, ::1], float64[::1], float64[:, ::1])",
            reference=_point_features_numpy, context=True)
def _point_features(xy, Z, s, L, s1, L1):
    """Set ``points`` of N ≥ 3 points with depths into ``s`` (2N,), ``L`` (2N, 6), ``s1`` (4,), ``L1`` (4, 6):
    :meth:`_PointSet._evaluate_numpy` in loops. L is eq. (3); s1 = (x_m, y_m, σ²_x, σ²_y) of eqs. (11), (14) and
    L1 = J_mv L (eqs. 13, 15, 17) summed per point, without forming J_mv; the same FeatureErrors."""
    xm, ym = _valid_centroid(xy, Z)
    n = xy.shape[0]
    sxx = sxy = syy = 0.0
    for k in range(n):
        dx, dy = xy[k, 0] - xm, xy[k, 1] - ym
        sxx += dx * dx
        sxy += dx * dy
        syy += dy * dy
    spread = sxx + syy
    if sxx * syy - sxy * sxy <= _COLLINEAR_TOL * spread * spread:
        raise FeatureError(_POINTS_COLLINEAR)
    s1[0], s1[1], s1[2], s1[3] = xm, ym, sxx / n, syy / n
    L1[:, :] = 0.0
    inv_n = 1.0 / n
    for k in range(n):
        x, y = xy[k, 0], xy[k, 1]
        iz = 1.0 / Z[k]
        s[2 * k], s[2 * k + 1] = x, y
        Lx = (-iz, 0.0, x * iz, x * y, -1.0 - x * x, y)  # eq. (3)
        Ly = (0.0, -iz, y * iz, 1.0 + y * y, -(x * y), -x)
        wx, wy = 2.0 * inv_n * (x - xm), 2.0 * inv_n * (y - ym)  # eq. (15): J_v's entries
        for c in range(6):
            L[2 * k, c] = Lx[c]
            L[2 * k + 1, c] = Ly[c]
            L1[0, c] += inv_n * Lx[c]
            L1[1, c] += inv_n * Ly[c]
            L1[2, c] += wx * Lx[c]
            L1[3, c] += wy * Ly[c]


# ---------------------------------------------------------------------------------------------------
# eqs. (12)–(17): centroid and variance of N points as functions of the stacked coordinates


def centroid_jacobian(n: int) -> np.ndarray:
    """J_m = (1/N) [I2, …, I2] (2 × 2N), eq. (13)."""
    return np.tile(np.eye(2), (1, n)) / n


def variance_jacobian(xy: np.ndarray) -> np.ndarray:
    """J_v (2 × 2N) of eq. (15): (2/N) diag blocks (x_k − x_m, y_k − y_m)."""
    n = xy.shape[0]
    d = xy - xy.mean(axis=0)
    J = np.zeros((2, 2 * n))
    J[0, 0::2] = d[:, 0]
    J[1, 1::2] = d[:, 1]
    return J * (2.0 / n)


def variance_task(xy: np.ndarray) -> np.ndarray:
    """s_v = (1/N) Σ ((x_k − x_m)², (y_k − y_m)²) = (μ20, μ02)/m00, eq. (14)."""
    d = xy - xy.mean(axis=0)
    return (d * d).mean(axis=0)


# ---------------------------------------------------------------------------------------------------
# input handling


def _check_depth_source(depths: object, plane: object) -> None:
    if (depths is None) == (plane is None):
        raise FeatureError("discrete points need exactly one of depths (N,) or plane (A, B, C)")


def object_moments(
    points: np.ndarray | None = None,
    depths: np.ndarray | None = None,
    polygon: np.ndarray | None = None,
    plane: np.ndarray | None = None,
    order: int = _ORDER,
) -> Moments:
    """Moments with rows of the object described by the :func:`evaluate` arguments, after rejecting
    degenerate input (too few points, zero area, collinear points)."""
    if (points is None) == (polygon is None):
        raise FeatureError("give exactly one of points (discrete object) or polygon (dense object)")
    if points is not None:
        _check_depth_source(depths, plane)
        xy = check_points(points)
        mom = point_moments(xy, depths, plane, order)
    else:
        if depths is not None:
            raise FeatureError("a dense polygon takes a plane (A, B, C), not per-point depths")
        if plane is None:
            raise FeatureError("a dense polygon needs its plane (A, B, C) for the interaction matrix")
        mom = polygon_moments(polygon, plane, order)
    mu = mom.mu
    _check_not_collinear(float(mu[2, 0]), float(mu[1, 1]), float(mu[0, 2]))
    return mom


# ---------------------------------------------------------------------------------------------------
# feature sets


class FeatureSet(ABC):
    """A named feature vector with its kept partition (eq. 23); see :func:`get_feature_set`."""

    name: str
    kept_names: tuple[str, ...]
    variance_index: tuple[int, ...]

    @abstractmethod
    def names(self, n_points: int = 4) -> tuple[str, ...]:
        """Feature names (``n_points`` matters only for ``points``)."""

    @abstractmethod
    def evaluate(
        self,
        points: np.ndarray | None = None,
        depths: np.ndarray | None = None,
        polygon: np.ndarray | None = None,
        plane: np.ndarray | None = None,
    ) -> FeatureValue:
        """Features and interaction matrices; arguments as for :func:`evaluate`."""

    @abstractmethod
    def allocate(self, n_points: int) -> FeatureValue:
        """Arrays for :meth:`evaluate_into` of ``n_points`` (≥ 3) discrete points (values undefined)."""

    def evaluate_moments(self, mom: Moments) -> FeatureValue:
        """The features of given moments with rows (:class:`Moments`, e.g. a segmented region's); only the
        moment sets have them."""
        raise FeatureError(f"feature set {self.name!r} is not a function of moments: it needs discrete points")

    def referenced(self, points=None, depths=None, polygon=None, plane=None) -> FeatureSet:
        """This set bound to a reference view (the desired one), for sets normalised by it (``tc``);
        arguments as for :meth:`evaluate`. The paper's sets need none: themselves."""
        return self

    def evaluate_into(self, points: np.ndarray, depths: np.ndarray, out: FeatureValue) -> FeatureValue:
        """The features of discrete ``points`` (N, 2) with ``depths`` (N,) written into ``out`` (from
        :meth:`allocate` with the same N) and returned: the control loop's evaluation, one compiled call
        and no allocation per step (for C-contiguous float64 ``points`` and ``depths``; other arrays take the
        numpy path). Equal to :meth:`evaluate` (which this numpy reference calls and copies from); the same
        FeatureErrors."""
        return _copy_value(self.evaluate(points=points, depths=depths), out)


def _copy_value(value: FeatureValue, out: FeatureValue) -> FeatureValue:
    for dst, src in ((out.s, value.s), (out.L, value.L), (out.s1, value.s1), (out.L1, value.L1)):
        dst[...] = src
    return out


def _too_few(n_points: int) -> None:
    if n_points < 3:
        raise FeatureError(f"points: need at least 3, got {n_points}")


class _MomentSet(FeatureSet):
    """Six moment features built from blocks; the first ``n_kept`` are s1 (eq. 23)."""

    def __init__(
        self,
        name: str,
        blocks: tuple[tuple[Block, tuple[str, ...]], ...],
        n_kept: int,
        variance_index: tuple[int, ...],
        kernel: int | None = None,
    ) -> None:
        self.name = name
        self._kernel = kernel  # ``which`` of _moment_features, None for a set it does not compute
        self._blocks = tuple(b for b, _ in blocks)
        self._names = tuple(n for _, ns in blocks for n in ns)
        self._n_kept = n_kept
        self.kept_names = self._names[:n_kept]
        self.variance_index = variance_index

    def names(self, n_points: int = 4) -> tuple[str, ...]:
        return self._names

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        if self._kernel is not None and polygon is None and plane is None:
            n = _kernel_points(points, depths)
            if n:
                return self.evaluate_into(points, depths, self.allocate(n))
        return self.evaluate_general(points, depths, polygon, plane)

    def allocate(self, n_points: int) -> FeatureValue:
        _too_few(n_points)
        s, L, k = np.empty(6), np.empty((6, 6)), self._n_kept
        return FeatureValue(s, L, self._names, s[:k], L[:k], self.kept_names)  # s1, L1: views of s, L

    def evaluate_into(self, points: np.ndarray, depths: np.ndarray, out: FeatureValue) -> FeatureValue:
        if self._kernel is None:
            return super().evaluate_into(points, depths, out)
        _moment_features(self, points, depths, self._kernel, out.s, out.L)
        return out

    def evaluate_general(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        """Through :class:`Moments` and the feature blocks: any object (points, polygon), any order."""
        return self.evaluate_moments(object_moments(points, depths, polygon, plane))

    def evaluate_moments(self, mom: Moments) -> FeatureValue:
        """The features of given moments with rows (e.g. a segmented region's pixel moments, eq. 5)."""
        parts = [block(mom) for block in self._blocks]
        s = np.concatenate([v for v, _ in parts])
        L = np.concatenate([r for _, r in parts])
        k = self._n_kept
        return FeatureValue(s, L, self._names, s[:k], L[:k], self.kept_names)


@lru_cache(maxsize=64)
def _point_names(n: int) -> tuple[str, ...]:
    return tuple(f"{c}_{k}" for k in range(1, n + 1) for c in ("x", "y"))


class _PointSet(FeatureSet):
    """Stacked image points, eq. (3); kept task centroid + variance, eqs. (12)–(17)."""

    def __init__(self) -> None:
        self.name = "points"
        self.kept_names = ("x_m", "y_m", "var_x", "var_y")
        self.variance_index = (2, 3)

    def names(self, n_points: int = 4) -> tuple[str, ...]:
        return _point_names(n_points)

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        if polygon is not None or points is None:
            raise FeatureError("feature set 'points' needs discrete points, not a polygon")
        n = _kernel_points(points, depths) if plane is None else 0
        if n:
            return self.evaluate_into(points, depths, self.allocate(n))
        return self._evaluate_numpy(points, depths, plane)

    def _evaluate_numpy(self, points, depths, plane) -> FeatureValue:
        """The numpy reference of :func:`_point_features` (and the path for planes)."""
        _check_depth_source(depths, plane)
        xy = check_points(points)
        n = xy.shape[0]
        Z = check_depths(depths, n) if plane is None else plane_depths(xy, check_plane(plane))
        d = xy - xy.mean(axis=0)
        if np.linalg.det(d.T @ d) <= _COLLINEAR_TOL * float((d * d).sum()) ** 2:
            raise FeatureError(_POINTS_COLLINEAR)
        L = point_interaction_matrix(xy, Z)
        J_mv = np.vstack((centroid_jacobian(n), variance_jacobian(xy)))  # eq. (17)
        s1 = np.concatenate((xy.mean(axis=0), variance_task(xy)))
        return FeatureValue(xy.ravel(), L, _point_names(n), s1, J_mv @ L, self.kept_names)

    def allocate(self, n_points: int) -> FeatureValue:
        _too_few(n_points)
        return FeatureValue(np.empty(2 * n_points), np.empty((2 * n_points, 6)), _point_names(n_points),
                            np.empty(4), np.empty((4, 6)), self.kept_names)

    def evaluate_into(self, points: np.ndarray, depths: np.ndarray, out: FeatureValue) -> FeatureValue:
        _point_features(self, points, depths, out.s, out.L, out.s1, out.L1)
        return out


_SETS: dict[str, FeatureSet] = {
    fs.name: fs
    for fs in (
        _MomentSet(
            "s",
            ((centroid, ("x_m", "y_m")), (second_moments, ("mu02", "mu20")), (px_py, ("p_x", "p_y"))),
            n_kept=4,
            variance_index=(2, 3),
            kernel=0,
        ),
        _MomentSet(
            "s_prime",
            (
                (centroid, ("x_m", "y_m")),
                (area, ("a",)),
                (sx_sy, ("s_x", "s_y")),
                (orientation, ("alpha",)),
            ),
            n_kept=3,
            variance_index=(2,),
            kernel=1,
        ),
        _PointSet(),
    )
}



FEATURE_SET_NAMES: tuple[str, ...] = tuple(_SETS)  # the registered names, in registration order


def register_feature_set(feature_set: FeatureSet) -> None:
    """Add a feature set to the registry under its name. A set built on the blocks above in a module of its
    own (``features_tc``) registers itself there; ``vsrun.vision`` imports it, so every set is registered
    before any is looked up."""
    global FEATURE_SET_NAMES
    _SETS[feature_set.name] = feature_set
    FEATURE_SET_NAMES = tuple(_SETS)


def get_feature_set(name: str) -> FeatureSet:
    """The feature set called ``name`` (one of :data:`FEATURE_SET_NAMES`)."""
    try:
        return _SETS[name]
    except (KeyError, TypeError):
        raise FeatureError(f"unknown feature set {name!r}; valid: {', '.join(_SETS)}") from None


def evaluate(
    name: str,
    *,
    points: np.ndarray | None = None,
    depths: np.ndarray | None = None,
    polygon: np.ndarray | None = None,
    plane: np.ndarray | None = None,
) -> FeatureValue:
    """Evaluate feature set ``name``.

    ``points`` (N, 2) normalised + ``depths`` (N,): discrete object; ``points`` + ``plane`` (A, B, C):
    discrete points on the plane 1/Z = A x + B y + C; ``polygon`` (N, 2) vertices + ``plane``: dense
    object. Degenerate input raises :class:`vsrun.errors.FeatureError`.
    """
    return get_feature_set(name).evaluate(points=points, depths=depths, polygon=polygon, plane=plane)
