"""Estimated interaction matrix L̂ of eq. (29) (and its kept partition L̂1, eq. 23).

``mode``: "desired" L̂ = L|s=s_des (constant), "current" L̂ = L(t), "mean" L̂ = ½ (L|s=s_des + L(t))
(eq. 29). ``depth`` says which depths enter L(t): "true" (the measured ones), "desired" (every point at
the desired depth z_des, the usual IBVS approximation of section II.A), "plane" (a plane estimate
1/Z = A x + B y + C given by the caller, e.g. from an observer).
"""

from __future__ import annotations

import math

import numpy as np

from vsrun import jit
from vsrun.errors import ConfigError
from vsrun.vision.features import FeatureSet, FeatureValue
from vsrun.vision.moments import check_plane, check_points, plane_depths

__all__ = ["InteractionEstimator", "ESTIMATOR_MODES", "DEPTH_SOURCES", "target_plane", "target_plane_numpy"]

ESTIMATOR_MODES: tuple[str, ...] = ("desired", "current", "mean")
DEPTH_SOURCES: tuple[str, ...] = ("true", "desired", "plane")


def _mean_numpy(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """:func:`_mean` in numpy (its reference)."""
    np.add(a, b, out=out)
    out *= 0.5


@jit.kernel("void(float64[:, ::1], float64[:, ::1], float64[:, ::1])", reference=_mean_numpy)
def _mean(a, b, out):
    """½ (a + b) into ``out``: the "mean" of eq. (29), in loops where numpy takes two calls (the same bits:
    ½ (a + b) and (a + b) · ½ round alike)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = (a[i, j] + b[i, j]) * 0.5


def target_plane(T_wc: np.ndarray, corners_world: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """(A, B, C) with 1/Z = A x + B y + C of the target plane in the frame of the camera at pose ``T_wc``
    (4, 4), from the first three of the target's world corners (N, 3): the plane of depth source "plane".
    Into ``out`` (3,) if given."""
    plane = np.empty(3) if out is None else out
    if not _target_plane(T_wc, corners_world, plane):  # shapes the kernel does not read: numpy words the errors
        _target_plane_numpy(T_wc, corners_world, plane)
    return plane


def target_plane_numpy(T_wc: np.ndarray, corners_world: np.ndarray) -> np.ndarray:
    """:func:`target_plane` in numpy (the reference of its kernel, and the VSRUN_JIT=0 path): the unit normal
    n of the corners' plane in the camera frame over the plane's distance d along it, n / d (n·X = d)."""
    n_w = np.cross(corners_world[1] - corners_world[0], corners_world[2] - corners_world[0])
    n_c = T_wc[:3, :3].T @ (n_w / np.linalg.norm(n_w))
    d = float(n_c @ (T_wc[:3, :3].T @ (corners_world[0] - T_wc[:3, 3])))
    return n_c / d


def _target_plane_numpy(T_wc, corners, plane):
    """The reference of :func:`_target_plane`: :func:`target_plane_numpy` into ``plane``; True."""
    plane[:] = target_plane_numpy(T_wc, corners)
    return True


@jit.kernel("boolean(float64[:, ::1], float64[:, ::1], float64[::1])", reference=_target_plane_numpy)
def _target_plane(T_wc, corners, plane):
    """:func:`target_plane_numpy` in scalars (one call where numpy takes about twenty, cross products and
    norms among them); False, with ``plane`` untouched, for shapes it does not read (the reference words
    those errors)."""
    if T_wc.shape[0] < 3 or T_wc.shape[1] != 4 or corners.shape[0] < 3 or corners.shape[1] != 3 \
            or plane.shape[0] != 3:
        return False
    u0, u1, u2 = corners[1, 0] - corners[0, 0], corners[1, 1] - corners[0, 1], corners[1, 2] - corners[0, 2]
    v0, v1, v2 = corners[2, 0] - corners[0, 0], corners[2, 1] - corners[0, 1], corners[2, 2] - corners[0, 2]
    n0, n1, n2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0  # the world normal, u × v
    norm = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
    w0, w1, w2 = corners[0, 0] - T_wc[0, 3], corners[0, 1] - T_wc[1, 3], corners[0, 2] - T_wc[2, 3]
    d = 0.0
    for i in range(3):  # n_c = R_wcᵀ n, and d = n_c · R_wcᵀ (corner 0 − camera centre)
        c = T_wc[0, i] * n0 + T_wc[1, i] * n1 + T_wc[2, i] * n2
        plane[i] = c
        d += c * (T_wc[0, i] * w0 + T_wc[1, i] * w1 + T_wc[2, i] * w2)
    for i in range(3):
        plane[i] /= d
    return True


def _plane_depths_numpy(xy, plane, Z):
    """The reference of :func:`_plane_depths`: :func:`vsrun.vision.moments.plane_depths` of the checked points
    and plane into ``Z``, with their errors; True."""
    Z[:] = plane_depths(check_points(xy), check_plane(plane))
    return True


@jit.kernel("boolean(float64[:, ::1], float64[::1], float64[::1])", reference=_plane_depths_numpy)
def _plane_depths(xy, plane, Z):
    """Z = 1 / (A x + B y + C) of every image point (N ≥ 3, 2) on a finite ``plane`` (A, B, C), into ``Z``
    (N,): what :func:`vsrun.vision.moments.plane_depths` after ``check_points`` and ``check_plane`` gives.
    False for anything those checks reject (other shapes, NaN or inf, 1/Z ≤ 0), whose errors the numpy
    path words."""
    n = xy.shape[0]
    if xy.shape[1] != 2 or n < 3 or plane.shape[0] != 3 or Z.shape[0] != n:
        return False
    A, B, C = plane[0], plane[1], plane[2]
    if not (np.isfinite(A) and np.isfinite(B) and np.isfinite(C)):
        return False
    for k in range(n):
        x, y = xy[k, 0], xy[k, 1]
        inv_z = x * A + y * B + C
        if not (np.isfinite(x) and np.isfinite(y) and inv_z > 0.0):
            return False
        Z[k] = 1.0 / inv_z
    return True


def _choice(kind: str, value: object, valid: tuple[str, ...]) -> str:
    if value not in valid:
        raise ConfigError(f"unknown {kind} {value!r}; valid: {', '.join(valid)}")
    return str(value)


class InteractionEstimator:
    """L̂ of eq. (29) for one feature set, desired value and depth source."""

    def __init__(
        self, feature_set: FeatureSet, mode: str, depth: str, desired: FeatureValue, z_des: float
    ) -> None:
        self.feature_set = feature_set
        self.mode = _choice("interaction estimator mode", mode, ESTIMATOR_MODES)
        self.depth = _choice("interaction depth source", depth, DEPTH_SOURCES)
        if not (isinstance(z_des, int | float) and math.isfinite(z_des) and z_des > 0.0):
            raise ConfigError(f"z_des must be a positive finite depth, got {z_des!r}")
        self.desired = desired
        self.z_des = float(z_des)
        self._kept_rows_lead = desired.L1.base is desired.L
        # the mean's output, reused every step; L̂1 is a view of L̂ when L1 = L[:k] (the moment sets)
        self._L = np.empty_like(desired.L)
        self._L1 = self._L[: desired.L1.shape[0]] if self._kept_rows_lead else np.empty_like(desired.L1)
        self._mean = jit.bind(_mean)  # of L̂: the desired L, the current one (the loop's buffers), this _L
        self._now: FeatureValue | None = None  # L(t) at the configured depths ("desired", "plane"), reused
        self._z_des = np.empty(0)
        self._depths = np.empty(0)  # depths on the plane (depth source "plane"), reused

    def _current(
        self, current: FeatureValue, points: np.ndarray, depths: np.ndarray, plane: np.ndarray | None
    ) -> FeatureValue:
        """L(t) with the configured depths; ``current`` is assumed computed with the true depths."""
        if self.depth == "true":
            return current
        if self.depth == "plane" and plane is not None:
            if self._depths.shape[0] != len(points):
                self._depths = np.empty(len(points))
            if not _plane_depths(points, plane, self._depths):  # what the kernel rejects: numpy words the errors
                _plane_depths_numpy(points, plane, self._depths)
            depths = self._depths  # points as given: the depths' function took them
        else:
            points = np.ascontiguousarray(check_points(points))  # what evaluate_into takes
            if self.depth == "desired":
                if self._z_des.shape[0] != points.shape[0]:
                    self._z_des = np.full(points.shape[0], self.z_des)
                depths = self._z_des
            else:
                if plane is None:
                    raise ConfigError("depth source 'plane' needs a plane estimate (A, B, C)")
                depths = plane_depths(points, check_plane(plane))
        if self._now is None or self._now.L.shape != current.L.shape:
            self._now = self.feature_set.allocate(points.shape[0])
        return self.feature_set.evaluate_into(points, depths, self._now)

    def estimate(
        self,
        current: FeatureValue,
        points: np.ndarray,
        depths: np.ndarray,
        plane: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(L̂ (n, 6), L̂1 (k, 6)) at the current image ``points`` (N, 2).

        ``current`` must have been evaluated at ``points`` with the true ``depths`` (N,) — the control
        loop's own evaluation — so depth source "true" reuses it instead of evaluating twice. The arrays
        returned may be this estimator's (or ``current``'s) buffers, overwritten by the next call: the loop
        reads them within the step.
        """
        if self.mode == "desired":
            return self.desired.L, self.desired.L1
        now = self._current(current, points, depths, plane)
        if self.mode == "current":
            return now.L, now.L1
        self._mean.call(self.desired.L, now.L, self._L)
        if not self._kept_rows_lead:  # else L1 = L[:k] (moment sets): one mean, the same bits
            _mean(self.desired.L1, now.L1, self._L1)
        return self._L, self._L1
