"""Image moments and their interaction matrices, eqs. (5)–(10), for discrete points and dense regions.

Storage: moments of order ≤ P live in a (P+1, P+1) array ``m[i, j] = m_ij`` (entries with i+j > P are
0) and their interaction rows (eq. 10) in a (P+1, P+1, 6) array, so that one vectorised pass yields
every moment and row of order ≤ P (no Python loop over orders).

Sources of moments:

- discrete points, eqs. (7)–(8) (unnormalised sums); rows exact from eq. (3) by the chain rule,
  L_mij = Σ_k [i x_k^(i-1) y_k^j, j x_k^i y_k^(j-1)] · L_k, with per-point depths (or depths of a plane);
- dense polygons, exactly, by Green's theorem (closed form per edge: each edge with the origin spans a
  signed triangle whose moments are polynomial in its vertices);
- dense regions given as an image, eq. (5) by the midpoint rule over pixel centres.

Dense rows use the closed form of Chaumette 2004 (IEEE T-RO 20(4)) for a planar object
1/Z = A x + B y + C, re-derived here from ṁ_ij = ∬ [∇(x^i y^j)·(ẋ, ẏ) + x^i y^j div(ẋ, ẏ)] dx dy with
(ẋ, ẏ) from eq. (3); it needs the raw moments of order P+1. Centred moments (eqs. 6, 8) and their rows
follow by the chain rule through the raw moments: μ_pq = Σ C(p,k) C(q,l) (−x_m)^(p−k) (−y_m)^(q−l) m_kl
and ∂μ_pq/∂x_m = −p μ_(p−1)q, ∂μ_pq/∂y_m = −q μ_p(q−1).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb, factorial

import numpy as np

from vsrun.errors import FeatureError
from vsrun.vision.camera import PinholeCamera, point_interaction_matrix

__all__ = [
    "Moments",
    "check_points",
    "check_depths",
    "check_plane",
    "plane_depths",
    "raw_moments_points",
    "raw_moments_polygon",
    "raw_moments_image",
    "points_interaction",
    "dense_interaction",
    "centred_moments",
    "point_moments",
    "polygon_moments",
    "image_moments",
]

DEFAULT_ORDER = 4
_AREA_TOL = 1e-12  # m00 below this fraction of the region's extent²: zero area


@dataclass(frozen=True)
class Moments:
    """Raw and centred moments of order ≤ ``order`` and, when depths are known, their rows (eq. 10).

    ``m[i, j]`` = m_ij, ``mu[i, j]`` = μ_ij, ``L_m[i, j]`` / ``L_mu[i, j]`` = their 1×6 interaction
    rows (``None`` when no depth information was given). ``discrete`` tells point sets (eqs. 7–8) from
    dense regions (eqs. 5–6); some features normalise differently for the two.
    """

    order: int
    discrete: bool
    m: np.ndarray
    mu: np.ndarray
    L_m: np.ndarray | None
    L_mu: np.ndarray | None

    @property
    def xm(self) -> float:
        """Centroid abscissa, eq. (11)."""
        return float(self.m[1, 0] / self.m[0, 0])

    @property
    def ym(self) -> float:
        """Centroid ordinate, eq. (11)."""
        return float(self.m[0, 1] / self.m[0, 0])


# ---------------------------------------------------------------------------------------------------
# index tables, built once per order


@dataclass(frozen=True)
class _Tables:
    order: int
    ar: np.ndarray  # (P+1,) 0..P
    tri: np.ndarray  # (P+1, P+1) 1.0 where i+j <= P
    lower: np.ndarray  # (P+1, P+1) 1.0 where k <= p
    binom: np.ndarray  # (P+1, P+1) C(p, k), 0 for k > p
    expo: np.ndarray  # (P+1, P+1) p - k clipped at 0
    tri_poly: np.ndarray  # (P+1, P+1, P+1, P+1) polygon edge coefficients, see raw_moments_polygon


@lru_cache(maxsize=8)
def _tables(order: int) -> _Tables:
    ar = np.arange(order + 1)
    i, j = np.meshgrid(ar, ar, indexing="ij")
    tri = (i + j <= order).astype(float)
    lower = (j <= i).astype(float)
    binom = np.array([[comb(p, k) for k in ar] for p in ar], dtype=float)
    expo = np.clip(i - j, 0, None)
    # ∬_triangle(0, a, b) x^p y^q = det(a, b) Σ_ij T[p,q,i,j] a_x^i b_x^(p-i) a_y^j b_y^(q-j), with
    # T = C(p,i) C(q,j) (i+j)! (p+q-i-j)! / (p+q+2)!  (x = u a + v b, ∬_simplex u^r v^s = r! s!/(r+s+2)!).
    T = np.zeros((order + 1,) * 4)
    for p in ar:
        for q in range(order + 1 - p):
            for a in range(p + 1):
                for b in range(q + 1):
                    T[p, q, a, b] = (
                        comb(p, a) * comb(q, b) * factorial(a + b) * factorial(p + q - a - b)
                    ) / factorial(p + q + 2)
    return _Tables(order, ar, tri, lower, binom, expo, T)


# ---------------------------------------------------------------------------------------------------
# validation (shared by features.py)


def _finite(a: np.ndarray, what: str) -> None:
    if not np.isfinite(a).all():
        raise FeatureError(f"{what} contains NaN or inf")


def check_points(xy: object, what: str = "points", min_count: int = 3) -> np.ndarray:
    """(N, 2) finite float array with N ≥ ``min_count``, else FeatureError."""
    a = np.asarray(xy, dtype=float)
    if a.ndim != 2 or a.shape[1] != 2:
        raise FeatureError(f"{what} must have shape (N, 2), got {a.shape}")
    if a.shape[0] < min_count:
        raise FeatureError(f"{what}: need at least {min_count}, got {a.shape[0]}")
    _finite(a, what)
    return a


def check_depths(depths: object, n: int) -> np.ndarray:
    """(n,) finite, strictly positive depths, else FeatureError."""
    Z = np.asarray(depths, dtype=float)
    if Z.shape != (n,):
        raise FeatureError(f"depths must have shape ({n},), got {Z.shape}")
    _finite(Z, "depths")
    if not (Z > 0.0).all():
        raise FeatureError("depths must be strictly positive (object in front of the camera)")
    return Z


def check_plane(plane: object) -> np.ndarray:
    """(A, B, C) of the object plane 1/Z = A x + B y + C, finite, else FeatureError."""
    abc = np.asarray(plane, dtype=float)
    if abc.shape != (3,):
        raise FeatureError(f"plane must be (A, B, C), got shape {abc.shape}")
    _finite(abc, "plane")
    return abc


def plane_depths(xy: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Depths of image points on the plane 1/Z = A x + B y + C; FeatureError if the plane is behind
    the camera at any of them (1/Z ≤ 0)."""
    inv_z = xy @ plane[:2] + plane[2]
    if not (inv_z > 0.0).all():
        raise FeatureError("plane (A, B, C) gives 1/Z <= 0 at some point: object not in front of camera")
    return 1.0 / inv_z


# ---------------------------------------------------------------------------------------------------
# raw moments


def _powers(v: np.ndarray, order: int) -> np.ndarray:
    """(N, P+1) array of v_k^i."""
    out = np.empty((v.shape[0], order + 1))
    out[:, 0] = 1.0
    for i in range(1, order + 1):  # P multiplications, cheaper than np.power for small P
        np.multiply(out[:, i - 1], v, out=out[:, i])
    return out


def raw_moments_points(xy: np.ndarray, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Raw moments of a discrete point set, eq. (7): m_ij = Σ_k x_k^i y_k^j."""
    return _point_terms(check_points(xy, min_count=1), None, order)[0]


def raw_moments_polygon(vertices: np.ndarray, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Exact moments, eq. (5) with I = 1, of the region inside a simple polygon (N, 2) (any
    orientation, convex or not).

    Green's theorem turns the region integral into a sum over edges; each edge (a, b) contributes the
    signed moments of the triangle (0, a, b), closed form in ``_tables``. The signed sum is the region's
    moments times ±1 (the orientation), fixed by the sign of m00.
    """
    v = check_points(vertices, "polygon vertices")
    t = _tables(order)
    a = v
    b = np.roll(v, -1, axis=0)
    det = a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]
    # Xe[l, p, i] = a_x^i b_x^(p-i) (0 for i > p), likewise Ye.
    Xe = _powers(a[:, 0], order)[:, None, :] * _powers(b[:, 0], order)[:, t.expo] * t.lower
    Ye = _powers(a[:, 1], order)[:, None, :] * _powers(b[:, 1], order)[:, t.expo] * t.lower
    m = np.einsum("l,lpi,lqj,pqij->pq", det, Xe, Ye, t.tri_poly, optimize=True)
    return -m if m[0, 0] < 0.0 else m


def raw_moments_image(image: np.ndarray, camera: PinholeCamera, order: int = DEFAULT_ORDER,
                      origin: tuple[int, int] | None = None) -> np.ndarray:
    """Moments of a dense region given as an image, eq. (5) with intensity I(x, y) (binary or grey).

    Midpoint rule: each pixel contributes I · x^i y^j · dA at its centre (u + 0.5, v + 0.5), where
    dA = 1/(fx fy) is the pixel area in normalised units, so the result converges to eq. (5) as the
    resolution grows. ``image`` is indexed [row v, column u] and must match the camera size, or, with
    ``origin`` (u0, v0), be the window of the frame whose first pixel that is (the intensity 0 outside it).
    """
    img = np.asarray(image, dtype=float)
    u0, v0 = origin or (0, 0)
    h, w = img.shape if img.ndim == 2 else (-1, -1)
    if (img.shape != (camera.height, camera.width) if origin is None else
            not (0 <= u0 and 0 <= v0 and 0 < w and u0 + w <= camera.width and 0 < h and v0 + h <= camera.height)):
        raise FeatureError(
            f"image shape {img.shape} at {origin or (0, 0)} does not fit the camera (height, width) "
            f"{(camera.height, camera.width)}"
        )
    _finite(img, "image")
    x = (np.arange(u0, u0 + w) + 0.5 - camera.cx) / camera.fx
    y = (np.arange(v0, v0 + h) + 0.5 - camera.cy) / camera.fy
    X = _powers(x, order)  # (W, P+1)
    Y = _powers(y, order)  # (H, P+1)
    m = X.T @ img.T @ Y / (camera.fx * camera.fy)
    return m * _tables(order).tri


# ---------------------------------------------------------------------------------------------------
# interaction rows


def points_interaction(xy: np.ndarray, depths: np.ndarray, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Exact rows of the raw moments of a point set (eqs. 3, 7, 9): (P+1, P+1, 6).

    L_mij = Σ_k (i x_k^(i-1) y_k^j L_xk + j x_k^i y_k^(j-1) L_yk), L_xk, L_yk the rows of eq. (3).
    """
    xy = check_points(xy, min_count=1)
    return _point_terms(xy, check_depths(depths, xy.shape[0]), order)[1]


def _point_terms(
    xy: np.ndarray, depths: np.ndarray | None, order: int
) -> tuple[np.ndarray, np.ndarray | None]:
    """Raw moments and (when depths are given) their rows from one set of powers (validated input)."""
    t = _tables(order)
    X = _powers(xy[:, 0], order)
    Y = _powers(xy[:, 1], order)
    m = (X.T @ Y) * t.tri
    if depths is None:
        return m, None
    n = xy.shape[0]
    # Stack d/dx and d/dy contributions along k so one contraction does both:
    # U[2k] = i x^(i-1), V[2k] = y^j (times L_xk); U[2k+1] = x^i, V[2k+1] = j y^(j-1) (times L_yk).
    U = np.zeros((2 * n, order + 1))
    V = np.zeros((2 * n, order + 1))
    U[0::2, 1:] = X[:, :-1] * t.ar[1:]
    U[1::2] = X
    V[0::2] = Y
    V[1::2, 1:] = Y[:, :-1] * t.ar[1:]
    Lp = point_interaction_matrix(xy, depths)  # rows 2k = x_k, 2k+1 = y_k, eq. (3)
    return m, np.einsum("ki,kj,kc->ijc", U, V, Lp) * t.tri[:, :, None]


def dense_interaction(m_ext: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """Rows of the moments of a dense planar region, Chaumette 2004 (eq. 10 closed form).

    ``m_ext`` holds the raw moments to order P+1 ((P+2, P+2)); returns the rows of order ≤ P,
    (P+1, P+1, 6), for the object plane 1/Z = A x + B y + C:
      m_vx = −i(A m_ij + B m_{i−1,j+1} + C m_{i−1,j}) − A m_ij
      m_vy = −j(A m_{i+1,j−1} + B m_ij + C m_{i,j−1}) − B m_ij
      m_vz = (i+j+3)(A m_{i+1,j} + B m_{i,j+1} + C m_ij) − C m_ij
      m_ωx = (i+j+3) m_{i,j+1} + j m_{i,j−1}
      m_ωy = −(i+j+3) m_{i+1,j} − i m_{i−1,j}
      m_ωz = i m_{i−1,j+1} − j m_{i+1,j−1}
    """
    order = m_ext.shape[0] - 2
    t = _tables(order)
    A, B, C = plane
    n = order + 1
    mp = np.zeros((n + 3, n + 3))
    mp[1 : n + 2, 1 : n + 2] = m_ext  # zero border: m with a negative index is 0

    def sh(di: int, dj: int) -> np.ndarray:
        return mp[1 + di : 1 + di + n, 1 + dj : 1 + dj + n]

    i = t.ar[:, None].astype(float)
    j = t.ar[None, :].astype(float)
    M = sh(0, 0)
    k3 = i + j + 3.0
    L = np.empty((n, n, 6))
    L[..., 0] = -i * (A * M + B * sh(-1, 1) + C * sh(-1, 0)) - A * M
    L[..., 1] = -j * (A * sh(1, -1) + B * M + C * sh(0, -1)) - B * M
    L[..., 2] = k3 * (A * sh(1, 0) + B * sh(0, 1) + C * M) - C * M
    L[..., 3] = k3 * sh(0, 1) + j * sh(0, -1)
    L[..., 4] = -k3 * sh(1, 0) - i * sh(-1, 0)
    L[..., 5] = i * sh(-1, 1) - j * sh(1, -1)
    return L * t.tri[:, :, None]


# ---------------------------------------------------------------------------------------------------
# centred moments


def centred_moments(m: np.ndarray, L_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Centred moments μ (eqs. 6, 8) from raw moments, and their rows by the chain rule.

    μ = Bx m Byᵀ with Bx[p, k] = C(p, k) (−x_m)^(p−k) (binomial expansion of (x − x_m)^p); the rows add
    −p μ_(p−1)q L_xm − q μ_p(q−1) L_ym, L_xm = (L_m10 − x_m L_m00)/m00 (eq. 11).
    """
    order = m.shape[0] - 1
    t = _tables(order)
    m00 = m[0, 0]
    xm, ym = m[1, 0] / m00, m[0, 1] / m00
    Bx = t.binom * (-xm) ** t.expo * t.lower
    By = t.binom * (-ym) ** t.expo * t.lower
    mu = (Bx @ m @ By.T) * t.tri
    if L_m is None:
        return mu, None
    L_xm = (L_m[1, 0] - xm * L_m[0, 0]) / m00
    L_ym = (L_m[0, 1] - ym * L_m[0, 0]) / m00
    # Bx L_m[..., c] Byᵀ for the six columns at once (matmul broadcasts over the leading axis).
    L_mu = (Bx @ L_m.transpose(2, 0, 1) @ By.T).transpose(1, 2, 0)
    p = t.ar[:, None]
    q = t.ar[None, :]
    mu_pm1 = np.zeros_like(mu)
    mu_pm1[1:] = mu[:-1]  # μ_(p−1)q
    mu_qm1 = np.zeros_like(mu)
    mu_qm1[:, 1:] = mu[:, :-1]  # μ_p(q−1)
    L_mu -= (p * mu_pm1)[:, :, None] * L_xm + (q * mu_qm1)[:, :, None] * L_ym
    return mu, L_mu * t.tri[:, :, None]


# ---------------------------------------------------------------------------------------------------
# one-call builders


def point_moments(
    xy: np.ndarray,
    depths: np.ndarray | None = None,
    plane: np.ndarray | None = None,
    order: int = DEFAULT_ORDER,
) -> Moments:
    """Moments of a discrete point set (eqs. 7–8) with rows from per-point ``depths`` or from the
    ``plane`` the points lie on (depths 1/(A x + B y + C)); no rows when neither is given."""
    xy = check_points(xy, min_count=1)
    if depths is not None and plane is not None:
        raise FeatureError("give either depths or plane for discrete points, not both")
    if plane is not None:
        depths = plane_depths(xy, check_plane(plane))
    if depths is not None:
        depths = check_depths(depths, xy.shape[0])
    m, L_m = _point_terms(xy, depths, order)
    mu, L_mu = centred_moments(m, L_m)
    return Moments(order, True, m, mu, L_m, L_mu)


def _dense(m_ext: np.ndarray, plane: np.ndarray | None, order: int, scale: float) -> Moments:
    """Dense moments from raw moments of order P+1; ``scale`` (an area) sets the zero-area threshold."""
    if not m_ext[0, 0] > _AREA_TOL * scale:
        raise FeatureError("dense region has zero area (m00 ~ 0): centroid undefined")
    m = m_ext[: order + 1, : order + 1] * _tables(order).tri
    L_m = None if plane is None else dense_interaction(m_ext, plane)
    mu, L_mu = centred_moments(m, L_m)
    return Moments(order, False, m, mu, L_m, L_mu)


def polygon_moments(
    vertices: np.ndarray, plane: np.ndarray | None = None, order: int = DEFAULT_ORDER
) -> Moments:
    """Exact moments of a dense polygonal region; rows when the object ``plane`` (A, B, C) is known."""
    v = check_points(vertices, "polygon vertices")
    if plane is not None:
        plane = check_plane(plane)
        plane_depths(v, plane)  # 1/Z is affine: positive at the vertices ⇒ positive inside
    extent = float(np.ptp(v, axis=0).max()) ** 2
    return _dense(raw_moments_polygon(v, order + 1), plane, order, extent)


def image_moments(
    image: np.ndarray, camera: PinholeCamera, plane: np.ndarray | None = None, order: int = DEFAULT_ORDER,
    origin: tuple[int, int] | None = None,
) -> Moments:
    """Moments of a dense region given as an image (eq. 5), or a window of it at ``origin``
    (:func:`raw_moments_image`); rows for a planar object when ``plane`` is known (the closed form assumes
    constant intensity along the motion, as eq. 5 usually does)."""
    if plane is not None:
        plane = check_plane(plane)
    pixel_area = 1.0 / (camera.fx * camera.fy)
    return _dense(raw_moments_image(image, camera, order + 1, origin), plane, order, pixel_area)
