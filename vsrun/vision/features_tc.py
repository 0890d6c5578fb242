"""Feature set ``tc``: the moment features of Tahri and Chaumette 2005 for non-symmetric planar objects, with
the orientation α made unambiguous over (−π, π] by the third-order moments (as ViSP's vpFeatureMomentCommon
with vpMomentAlpha).

    s = (x_n, y_n, a_n, P_x, P_y, α)

Equation numbers: "eq. (n)" is the implemented paper's (Sadeghian et al.). Tahri & Chaumette 2005's own
equation numbers could not be checked against its text; each feature below cites instead the ViSP class that
implements it and that class's documented formula.

- a_n = Z* √(a*/a), x_n = a_n x_g, y_n = a_n y_g: the normalised area and centroid of Tahri & Chaumette
  2005 (ViSP's vpMomentAreaNormalized, a_n = Z* √(a*/a), and vpMomentGravityCenterNormalized, x_n = a_n x_g;
  a = μ20 + μ02 for discrete points, m00 for dense regions, as :func:`vsrun.vision.features.normaliser`;
  a*, Z*: the desired view's). For an object parallel to the image a_n = Z, and x_n, y_n, a_n are driven by
  v_x, v_y, v_z alone (rows −1 there).
- P_x = I1/I3², P_y = a I2/I3³: the invariants of eq. (19) with I3 = μ20 + μ02 (see features.py), ViSP's
  vpMomentCInvariant::Px, Py (values 12, 13); they vary with ω_x, ω_y and not with the in-plane motion.
- α: ½ atan2(2μ11, μ20 − μ02) (the orientation after eq. 19; ViSP's vpMomentAlpha) is only defined modulo π.
  The third-order moments, written as the complex moments c30 = Σ z³ and c21 = Σ |z|² z of the centred points
  z = x + i y, turn by 3θ and θ when the image turns by θ, and change sign under a half turn. With the reference's
  (α*, c30*, c21*): δ̃ = α − α* wrapped into (−π/2, π/2]; if the current moments turned back by δ̃ disagree with
  the reference, Re(c30 e^(−3iδ̃) c̄30*) + Re(c21 e^(−iδ̃) c̄21*) < 0, the turn is δ̃ ± π instead; α = α* + δ, δ
  in (−π, π]. ViSP decides the same half turn from the signs of the rotated μ30, μ21, μ12, μ03 and wraps α
  itself into [−π, π]; measuring δ from α* puts the only jump of α half a turn from the goal.
  The branch is constant between jumps, so α's row is that of ½ atan2 (−1 on ω_z for a parallel view).

Every row is analytic, by the chain rule through the moment rows of :mod:`vsrun.vision.moments`.

The set is normalised by a reference view (the desired one): :meth:`TahriChaumetteSet.referenced` binds it,
as the episode does. Unbound (``get_feature_set("tc")``) it uses the fixed :data:`CANONICAL` reference
a* Z*² = 1, α* = 0, (c30*, c21*) = (0, 1): a_n = 1/√a, and α the half turn that points c21 along +x.
For a centrally symmetric object (the rectangle) the third-order moments vanish: α is then kept modulo π
and P_y and its row are 0 — the set is not meant for such objects (``s_prime`` is).

Built on it, below: ``tc_points`` (tc and the points), ``tc_region`` (tc of the region the corners bound) and
``tc_plus`` (tc and the direction β of c21 from the principal axis).
"""

from __future__ import annotations

import cmath
import math
from dataclasses import dataclass

import numpy as np

from vsrun.errors import FeatureError
from vsrun.vision.camera import point_interaction_matrix
from vsrun.vision.features import (
    FeatureSet,
    FeatureValue,
    centroid,
    normaliser,
    object_moments,
    orientation,
    px_py,
    register_feature_set,
)
from vsrun.vision.moments import Moments, check_plane, plane_depths

__all__ = ["CANONICAL", "TCReference", "TahriChaumetteSet", "TCPointsSet", "TCRegionSet", "TCPlusSet",
           "plane_through", "reference_of", "third_order"]

NAMES = ("x_n", "y_n", "a_n", "P_x", "P_y", "alpha")
N_KEPT = 3  # s1 = (x_n, y_n, a_n): centroid and area, the kept task of eq. (23)
_SYMMETRIC_TOL = 1e-10  # (|c30|² + |c21|²) / I3³ below this: third-order moments ~ 0 (centrally symmetric)


@dataclass(frozen=True, slots=True)
class TCReference:
    """The desired view's values the features are normalised by: a*, Z*, α* and the complex third-order
    moments c30*, c21*; ``symmetric`` when those vanish (α then only modulo π)."""

    a: float
    z: float
    alpha: float
    c30: complex
    c21: complex
    symmetric: bool


CANONICAL = TCReference(a=1.0, z=1.0, alpha=0.0, c30=0j, c21=1 + 0j, symmetric=False)


def third_order(mom: Moments) -> tuple[complex, complex]:
    """(c30, c21) = (Σ z³, Σ |z|² z) of the centred object, z = x + i y: (μ30 − 3μ12) + i(3μ21 − μ03) and
    (μ30 + μ12) + i(μ21 + μ03)."""
    mu = mom.mu
    return (complex(mu[3, 0] - 3.0 * mu[1, 2], 3.0 * mu[2, 1] - mu[0, 3]),
            complex(mu[3, 0] + mu[1, 2], mu[2, 1] + mu[0, 3]))


def _depth(mom: Moments, depths: np.ndarray | None, plane: np.ndarray | None) -> float:
    """Z* of a view: the mean point depth (points with depths), else the plane's depth at the centroid."""
    if depths is not None:
        return float(np.mean(depths))
    return float(plane_depths(np.array([[mom.xm, mom.ym]]), plane)[0])


def reference_of(mom: Moments, depths: np.ndarray | None, plane: np.ndarray | None) -> TCReference:
    """The reference a view gives (``depths`` of its points, or its ``plane``)."""
    a, _ = normaliser(mom)
    (alpha,), _ = orientation(mom)
    c30, c21 = third_order(mom)
    I3 = float(mom.mu[2, 0] + mom.mu[0, 2])
    symmetric = abs(c30) ** 2 + abs(c21) ** 2 <= _SYMMETRIC_TOL * I3**3
    return TCReference(float(a), _depth(mom, depths, plane), float(alpha), c30, c21, bool(symmetric))


def _turn(mom: Moments, alpha2: float, ref: TCReference) -> float:
    """δ in (−π, π]: the in-plane turn from the reference, from the second-order angle ``alpha2`` and, unless
    the reference is symmetric, the half turn the third-order moments decide (module docstring)."""
    d = math.remainder(alpha2 - ref.alpha, math.pi)  # in [−π/2, π/2]
    if ref.symmetric:
        return d
    c30, c21 = third_order(mom)
    agree = ((c30 * cmath.exp(-3j * d) * ref.c30.conjugate()).real
             + (c21 * cmath.exp(-1j * d) * ref.c21.conjugate()).real)
    if agree < 0.0:
        d = d + math.pi if d <= 0.0 else d - math.pi
    return d


class TahriChaumetteSet(FeatureSet):
    """s = (x_n, y_n, a_n, P_x, P_y, α) of Tahri & Chaumette 2005; kept s1 = (x_n, y_n, a_n)."""

    name = "tc"
    kept_names = NAMES[:N_KEPT]
    # a_n grows with the depth where the planners' variance lever assumes a variance ∝ 1/Z² (planning/variance.py):
    # none of s1 is scaled by them, the kept task is held.
    variance_index: tuple[int, ...] = ()

    def __init__(self, reference: TCReference = CANONICAL) -> None:
        self.reference = reference

    def names(self, n_points: int = 4) -> tuple[str, ...]:
        return NAMES

    def referenced(self, points=None, depths=None, polygon=None, plane=None) -> TahriChaumetteSet:
        """This set normalised by the view given (the desired one), arguments as for :meth:`evaluate`."""
        mom = object_moments(points, depths, polygon, plane)
        return TahriChaumetteSet(reference_of(mom, _checked_depths(points, depths), _checked_plane(plane)))

    def allocate(self, n_points: int) -> FeatureValue:
        if n_points < 3:
            raise FeatureError(f"points: need at least 3, got {n_points}")
        s, L = np.empty(6), np.empty((6, 6))
        return FeatureValue(s, L, NAMES, s[:N_KEPT], L[:N_KEPT], self.kept_names)

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        s, L = self.of_moments(object_moments(points, depths, polygon, plane))
        return FeatureValue(s, L, NAMES, s[:N_KEPT], L[:N_KEPT], self.kept_names)

    def of_moments(self, mom: Moments) -> tuple[np.ndarray, np.ndarray]:
        """(s, L) of the object whose moments (with rows) are ``mom``."""
        ref = self.reference
        s, L = np.empty(6), np.empty((6, 6))
        (xg, yg), L_g = centroid(mom)
        a, L_a = normaliser(mom)
        an = ref.z * math.sqrt(ref.a / a)
        L_an = (-0.5 * an / a) * L_a  # d(a^(−1/2)) = −½ a^(−3/2) da
        s[0], s[1], s[2] = an * xg, an * yg, an
        L[0] = an * L_g[0] + xg * L_an
        L[1] = an * L_g[1] + yg * L_an
        L[2] = L_an
        s[3:5], L[3:5] = px_py(mom)
        (alpha2,), L[5:6] = orientation(mom)
        s[5] = ref.alpha + _turn(mom, float(alpha2), ref)
        return s, L


def _checked_depths(points, depths) -> np.ndarray | None:
    return None if depths is None or points is None else np.asarray(depths, dtype=float)


def _checked_plane(plane) -> np.ndarray | None:
    return None if plane is None else check_plane(plane)


def plane_through(xy: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """(A, B, C) of the plane 1/Z = A x + B y + C through image points with depths (least squares over the
    points by its 3 × 3 normal equations, exact for coplanar ones)."""
    M = np.column_stack([xy, np.ones(len(xy))])
    return np.linalg.solve(M.T @ M, M.T @ (1.0 / depths))


class TCRegionSet(TahriChaumetteSet):
    """``tc_region``: ``tc`` of the dense region the corners bound, not of the corners as discrete points.

    A planar polygon projects onto the polygon of its projected vertices, so the region's moments (eq. 5, with
    Green's theorem, :func:`vsrun.vision.moments.polygon_moments`) follow exactly from the corner points, and its
    rows from the dense closed form on the object plane (fitted through the corners, :func:`plane_through`): the
    moments ``camera.features=region`` measures from pixels, without rendering (corners off one plane get the
    rows of the fitted plane, not of their own motion). a = m00 (the area), not μ20 + μ02,
    and every moment weighs the whole region rather than four points, so (P_x, P_y) of the region take a given
    value at other tilts than those of the points (docs/poses.md)."""

    name = "tc_region"

    def referenced(self, points=None, depths=None, polygon=None, plane=None) -> TCRegionSet:
        polygon, plane = _region(points, depths, polygon, plane)
        mom = object_moments(polygon=polygon, plane=plane)
        return TCRegionSet(reference_of(mom, None, plane))

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        polygon, plane = _region(points, depths, polygon, plane)
        return super().evaluate(polygon=polygon, plane=plane)


def _region(points, depths, polygon, plane) -> tuple[np.ndarray, np.ndarray]:
    """(polygon, plane) of the region: the corner ``points`` taken as its vertices, in order, with the plane
    through them (their ``depths``) or the ``plane`` given."""
    if polygon is not None:
        if plane is None:
            raise FeatureError("feature set 'tc_region' needs the region's plane (A, B, C)")
        return np.asarray(polygon, dtype=float), check_plane(plane)
    if points is None:
        raise FeatureError("feature set 'tc_region' needs the region's corner points or its polygon")
    xy = np.asarray(points, dtype=float)
    if plane is not None:
        return xy, check_plane(plane)
    if depths is None:
        raise FeatureError("feature set 'tc_region' needs the corners' depths or the plane (A, B, C)")
    return xy, plane_through(xy, np.asarray(depths, dtype=float))


class TCPlusSet(FeatureSet):
    """``tc_plus``: ``tc`` with a seventh feature, β = arg(c21) − α, the direction of the third-order moment
    c21 = Σ |z|² z (module docstring) from the principal axis α; a redundant moment-only set (7 rows) servoed
    through the pseudo-inverse of eq. (27).

    β is invariant to the image's translation, scale and in-plane turn, and moves with ω_x, ω_y. Where tc stops
    at another tilt with zero error, the image is, to first order in the object's size over its depth, the
    desired one stretched: the same second-order ellipse up to a turn, but with the third-order moments turned
    against the ellipse's axes, so β differs there (19°, 51°, −88° at three of them, docs/poses.md). β is
    measured from the reference's, wrapped into (−π, π] about it (its one jump half a turn from the goal, as
    α's); its row, from d arg(c21) = (Re c21 d Im c21 − Im c21 d Re c21)/|c21|², minus α's. The kept task is
    ``tc``'s (x_n, y_n, a_n). For a centrally symmetric object (c21 = 0) β and its row are 0, as tc's P_y."""

    name = "tc_plus"
    kept_names = NAMES[:N_KEPT]
    variance_index: tuple[int, ...] = ()
    _NAMES = NAMES + ("beta",)

    def __init__(self, tc: TahriChaumetteSet | None = None, beta_ref: float = 0.0) -> None:
        self.tc = tc or TahriChaumetteSet()
        self.beta_ref = beta_ref

    def names(self, n_points: int = 4) -> tuple[str, ...]:
        return self._NAMES

    def referenced(self, points=None, depths=None, polygon=None, plane=None) -> TCPlusSet:
        tc = self.tc.referenced(points, depths, polygon, plane)
        mom = object_moments(points, depths, polygon, plane)
        s, _ = tc.of_moments(mom)
        if tc.reference.symmetric:
            return TCPlusSet(tc, 0.0)
        c21 = third_order(mom)[1]
        return TCPlusSet(tc, math.remainder(cmath.phase(c21) - float(s[5]), 2.0 * math.pi))

    def allocate(self, n_points: int) -> FeatureValue:
        if n_points < 3:
            raise FeatureError(f"points: need at least 3, got {n_points}")
        s, L = np.empty(7), np.empty((7, 6))
        return FeatureValue(s, L, self._NAMES, s[:N_KEPT], L[:N_KEPT], self.kept_names)

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        mom = object_moments(points, depths, polygon, plane)
        s6, L6 = self.tc.of_moments(mom)
        s, L = np.empty(7), np.empty((7, 6))
        s[:6], L[:6] = s6, L6
        if self.tc.reference.symmetric:  # c21 ≡ 0 on a centrally symmetric object: β undefined, as tc's P_y
            s[6], L[6] = 0.0, 0.0
            return FeatureValue(s, L, self._NAMES, s[:N_KEPT], L[:N_KEPT], self.kept_names)
        mu, L_mu = mom.mu, mom.L_mu
        re, im = mu[3, 0] + mu[1, 2], mu[2, 1] + mu[0, 3]
        L_re, L_im = L_mu[3, 0] + L_mu[1, 2], L_mu[2, 1] + L_mu[0, 3]
        beta = math.atan2(im, re) - s6[5]
        s[6] = self.beta_ref + math.remainder(beta - self.beta_ref, 2.0 * math.pi)
        L[6] = (re * L_im - im * L_re) / (re * re + im * im) - L6[5]
        return FeatureValue(s, L, self._NAMES, s[:N_KEPT], L[:N_KEPT], self.kept_names)


class TCPointsSet(FeatureSet):
    """``tc_points``: the six features of ``tc`` stacked over the image points of eq. (3), a redundant set
    (6 + 2N rows) servoed through the pseudo-inverse of eq. (27).

    ``tc`` alone is not one-to-one: P_x, P_y take the same values at two tilts, so it can stop with zero error
    at a tilted pose (docs/poses.md). The points are one-to-one near the goal for a non-degenerate planar object,
    and ``tc``'s α keeps the in-plane turn unambiguous where the points alone would retreat along the axis
    (Chaumette's 180° case). The rows are those of the two sets; the kept task is ``tc``'s (x_n, y_n, a_n)."""

    name = "tc_points"
    kept_names = NAMES[:N_KEPT]
    variance_index: tuple[int, ...] = ()

    def __init__(self, tc: TahriChaumetteSet | None = None) -> None:
        self.tc = tc or TahriChaumetteSet()

    def names(self, n_points: int = 4) -> tuple[str, ...]:
        return NAMES + tuple(f"{c}_{k}" for k in range(1, n_points + 1) for c in ("x", "y"))

    def referenced(self, points=None, depths=None, polygon=None, plane=None) -> TCPointsSet:
        return TCPointsSet(self.tc.referenced(points, depths, polygon, plane))

    def allocate(self, n_points: int) -> FeatureValue:
        if n_points < 3:
            raise FeatureError(f"points: need at least 3, got {n_points}")
        n = 6 + 2 * n_points
        s, L = np.empty(n), np.empty((n, 6))
        return FeatureValue(s, L, self.names(n_points), s[:N_KEPT], L[:N_KEPT], self.kept_names)

    def evaluate(self, points=None, depths=None, polygon=None, plane=None) -> FeatureValue:
        if polygon is not None or points is None:
            raise FeatureError("feature set 'tc_points' needs discrete points, not a polygon")
        xy = np.asarray(points, dtype=float)
        if depths is None:
            depths = plane_depths(xy, check_plane(plane))
        moments = self.tc.evaluate(points=xy, depths=depths)
        s = np.concatenate((moments.s, xy.ravel()))
        L = np.vstack((moments.L, point_interaction_matrix(xy, np.asarray(depths, dtype=float))))
        return FeatureValue(s, L, self.names(xy.shape[0]), s[:N_KEPT], L[:N_KEPT], self.kept_names)


register_feature_set(TahriChaumetteSet())
register_feature_set(TCPointsSet())
register_feature_set(TCRegionSet())
register_feature_set(TCPlusSet())
