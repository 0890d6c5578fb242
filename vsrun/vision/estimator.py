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

__all__ = ["InteractionEstimator", "ESTIMATOR_MODES", "DEPTH_SOURCES"]

ESTIMATOR_MODES: tuple[str, ...] = ("desired", "current", "mean")
DEPTH_SOURCES: tuple[str, ...] = ("true", "desired", "plane")


def _mean(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """½ (a + b) into ``out``: the "mean" of eq. (29) (compiled: one call where numpy takes two, 0.3 against
    0.7 µs for 6 × 6)."""
    if _mean_kernel is not None:
        _mean_kernel(a, b, out)
        return out
    np.add(a, b, out=out)
    out *= 0.5
    return out


@jit.kernel("void(float64[:, ::1], float64[:, ::1], float64[:, ::1])")
def _mean_kernel(a, b, out):
    """:func:`_mean` in loops (the same bits: ½ (a + b) and (a + b) · ½ round alike)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            out[i, j] = (a[i, j] + b[i, j]) * 0.5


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
        self._now: FeatureValue | None = None  # L(t) at the configured depths ("desired", "plane"), reused
        self._z_des = np.empty(0)

    def _current(
        self, current: FeatureValue, points: np.ndarray, depths: np.ndarray, plane: np.ndarray | None
    ) -> FeatureValue:
        """L(t) with the configured depths; ``current`` is assumed computed with the true depths."""
        if self.depth == "true":
            return current
        points = np.ascontiguousarray(check_points(points))  # what evaluate_into takes
        n = points.shape[0]
        if self.depth == "desired":
            if self._z_des.shape[0] != n:
                self._z_des = np.full(n, self.z_des)
            depths = self._z_des
        else:
            if plane is None:
                raise ConfigError("depth source 'plane' needs a plane estimate (A, B, C)")
            depths = plane_depths(points, check_plane(plane))
        if self._now is None or self._now.L.shape != current.L.shape:
            self._now = self.feature_set.allocate(n)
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
        L = _mean(self.desired.L, now.L, self._L)
        if self._kept_rows_lead:  # L1 = L[:k] (moment sets): one mean, the same bits
            return L, self._L1
        return L, _mean(self.desired.L1, now.L1, self._L1)
