"""Pinhole camera: projection to normalised image coordinates, pixels, field of view, eq. (3).

Conventions (ARCHITECTURE.md): camera frame x right, y down, z along the optical axis; normalised
coordinates x = X/Z, y = Y/Z; pixel coordinates are continuous, pixel ``i`` spans ``[i, i + 1)`` so its
centre is at ``i + 0.5``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vsrun import jit
from vsrun.errors import FeatureError

__all__ = ["BEHIND_CAMERA", "PinholeCamera", "point_interaction_matrix"]

BEHIND_CAMERA = "cannot project points at or behind the camera (Z <= 0)"  # the reason, wherever it is given


# Compiled (vsrun.jit) beside their numpy references in PinholeCamera (tests/test_camera.py checks them equal).


@jit.helper
def _margin(xy, intrinsics):
    """:meth:`PinholeCamera.fov_margin_px` in one pass over the points; ``intrinsics`` = (fx, fy, cx, cy, w, h)."""
    fx, fy, cx, cy, width, height = intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3], intrinsics[4], \
        intrinsics[5]
    x_lo = x_hi = xy[0, 0]
    y_lo = y_hi = xy[0, 1]
    for k in range(1, xy.shape[0]):
        x_lo, x_hi = min(x_lo, xy[k, 0]), max(x_hi, xy[k, 0])
        y_lo, y_hi = min(y_lo, xy[k, 1]), max(y_hi, xy[k, 1])
    return min(fx * x_lo + cx, width - (fx * x_hi + cx), fy * y_lo + cy, height - (fy * y_hi + cy))


def _view_numpy(camera, T_wc, P, intrinsics, xy, Z):
    """The reference of :func:`_view` (``camera``: the :class:`PinholeCamera`): :meth:`PinholeCamera.project`
    of the camera-frame points into ``xy``, ``Z``, then their FOV margin and mean depth; (−∞, NaN) for a point
    at or behind the camera."""
    try:
        xy[:], Z[:] = camera.project((P - T_wc[:3, 3]) @ T_wc[:3, :3])  # R_wcᵀ (X − p) as a row-vector product
    except FeatureError:
        return -np.inf, np.nan
    return camera.fov_margin_px(xy), Z.sum() / Z.shape[0]


@jit.kernel("UniTuple(float64, 2)(float64[:, ::1], float64[:, ::1], float64[::1], float64[:, ::1], float64[::1])",
            reference=_view_numpy, context=True)
def _view(T_wc, P, intrinsics, xy, Z):
    """:meth:`PinholeCamera.view_into` in loops: x = X_c/Z, y = Y_c/Z with X_c = R_wcᵀ (X − p), then the FOV
    margin and the mean depth of the same points (one call per control step instead of three)."""
    z_sum = 0.0
    for k in range(P.shape[0]):
        d0, d1, d2 = P[k, 0] - T_wc[0, 3], P[k, 1] - T_wc[1, 3], P[k, 2] - T_wc[2, 3]
        z = d0 * T_wc[0, 2] + d1 * T_wc[1, 2] + d2 * T_wc[2, 2]
        if not z > 0.0:
            return -np.inf, np.nan
        xy[k, 0] = (d0 * T_wc[0, 0] + d1 * T_wc[1, 0] + d2 * T_wc[2, 0]) / z
        xy[k, 1] = (d0 * T_wc[0, 1] + d1 * T_wc[1, 1] + d2 * T_wc[2, 1]) / z
        Z[k] = z
        z_sum += z  # in order: numpy's pairwise sum adds the same way below 8 points
    return _margin(xy, intrinsics), z_sum / P.shape[0]


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of an ideal pinhole camera (focal lengths and principal point in pixels)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    # (fx, fy, cx, cy, width, height) as one float64 array: what the kernels take (one argument, not six)
    intrinsics: np.ndarray = field(init=False, repr=False, compare=False)
    # the kernel of view_into, whose caller's buffers keep their types (vsrun.jit.bind)
    _view_into: jit.Bound = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "intrinsics", np.array([self.fx, self.fy, self.cx, self.cy, self.width, self.height],
                                                        dtype=float))
        object.__setattr__(self, "_view_into", jit.bind(_view, self))

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> PinholeCamera:
        """MuJoCo's convention: ``fovy`` is the vertical field of view, pixels are square and the
        principal point is the image centre, so f = (height/2) / tan(fovy/2)."""
        if not (0.0 < fovy_deg < 180.0) or width <= 0 or height <= 0:
            raise FeatureError(f"invalid camera: fovy={fovy_deg} deg, size={width}x{height}")
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(fx=f, fy=f, cx=width / 2.0, cy=height / 2.0, width=int(width), height=int(height))

    def project(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-frame points (N, 3) → normalised coordinates (N, 2) and depths Z (N,)."""
        p = np.asarray(points_cam, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3:
            raise FeatureError(f"points_cam must have shape (N, 3), got {p.shape}")
        Z = p[:, 2]
        if not (Z > 0.0).all():
            raise FeatureError(BEHIND_CAMERA)
        return p[:, :2] / Z[:, None], Z.copy()

    def view(self, T_wc: np.ndarray, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) seen from the camera pose ``T_wc`` (4, 4): normalised coordinates (N, 2)
        and depths (N,), i.e. :meth:`project` of the camera-frame points R_wcᵀ (X − p)."""
        points_world = np.asarray(points_world, dtype=float)
        if np.shape(T_wc) != (4, 4) or points_world.ndim != 2 or points_world.shape[1] != 3 or not len(points_world):
            return self.project((points_world - T_wc[:3, 3]) @ T_wc[:3, :3])  # which words the error
        n = points_world.shape[0]
        xy, Z = np.empty((n, 2)), np.empty(n)
        if _view(self, T_wc, points_world, self.intrinsics, xy, Z)[0] == -np.inf:
            raise FeatureError(BEHIND_CAMERA)
        return xy, Z

    def view_into(self, T_wc: np.ndarray, points_world: np.ndarray, xy: np.ndarray,
                  Z: np.ndarray) -> tuple[float, float]:
        """:meth:`view` of N ≥ 1 points into the caller's buffers ``xy`` (N, 2) and ``Z`` (N,) (the kernel
        takes them C-contiguous float64, as ``T_wc`` and ``points_world``); returns the FOV margin of the points
        (:meth:`fov_margin_px`) and their mean depth: the control loop's observation in one call.
        (−∞, NaN) when a point is at or behind the camera (``xy``, ``Z`` then not meaningful). Every call of a
        camera takes arrays of the types of its first."""
        return self._view_into.call(T_wc, points_world, self.intrinsics, xy, Z)

    def to_pixels(self, xy: np.ndarray) -> np.ndarray:
        """Normalised coordinates (N, 2) → continuous pixel coordinates (u, v) (N, 2)."""
        xy = np.asarray(xy, dtype=float)
        return np.column_stack((self.fx * xy[:, 0] + self.cx, self.fy * xy[:, 1] + self.cy))

    def to_normalized(self, uv: np.ndarray) -> np.ndarray:
        """Continuous pixel coordinates (N, 2) → normalised coordinates (N, 2)."""
        uv = np.asarray(uv, dtype=float)
        return np.column_stack(((uv[:, 0] - self.cx) / self.fx, (uv[:, 1] - self.cy) / self.fy))

    def fov_margin_px(self, xy: np.ndarray) -> float:
        """Smallest signed distance (pixels) of any point to the image border; negative when a point
        is outside the image."""
        xy = np.asarray(xy, dtype=float)
        # extremes in normalised coordinates first (fx, fy > 0 keep the order): 2 reductions, no (N, 2) copy
        (x_lo, y_lo), (x_hi, y_hi) = xy.min(axis=0).tolist(), xy.max(axis=0).tolist()
        return min(self.fx * x_lo + self.cx, self.width - (self.fx * x_hi + self.cx),
                   self.fy * y_lo + self.cy, self.height - (self.fy * y_hi + self.cy))

    def in_view(self, xy: np.ndarray, margin_px: float = 0.0) -> bool:
        """True when every point is inside the image with at least ``margin_px`` pixels to spare."""
        return self.fov_margin_px(xy) >= margin_px


def point_interaction_matrix(xy: np.ndarray, Z: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Interaction matrix of N image points, eq. (3), stacked per point (rows 2k, 2k+1 = x_k, y_k):

        L_x = [−1/Z, 0, x/Z, x y, −(1 + x²), y],  L_y = [0, −1/Z, y/Z, 1 + y², −x y, −x].

    Deviation: the paper prints −x y as the ω_x entry of L_x; a moving pinhole camera gives +x y (as in
    Chaumette 2004), which the finite-difference tests confirm and eq. (30)'s s_x row needs.

    ``out`` (2N, 6), when given, is filled in place and returned (the control loop's hot path).
    Inputs are not validated here: callers (``moments``, ``features``) have already done it.
    """
    x = xy[:, 0]
    y = xy[:, 1]
    if out is None:
        out = np.empty((2 * x.shape[0], 6))
    rx = out[0::2]
    ry = out[1::2]
    # Strided column views and ufunc ``out=`` keep this free of temporaries.
    np.divide(-1.0, Z, out=rx[:, 0])
    rx[:, 1] = 0.0
    np.divide(x, Z, out=rx[:, 2])
    np.multiply(x, y, out=rx[:, 3])
    np.multiply(x, x, out=rx[:, 4])
    np.subtract(-1.0, rx[:, 4], out=rx[:, 4])
    rx[:, 5] = y
    ry[:, 0] = 0.0
    ry[:, 1] = rx[:, 0]
    np.divide(y, Z, out=ry[:, 2])
    np.multiply(y, y, out=ry[:, 3])
    ry[:, 3] += 1.0
    np.negative(rx[:, 3], out=ry[:, 4])
    np.negative(x, out=ry[:, 5])
    return out
