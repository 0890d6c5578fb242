"""Pixel noise propagated to the features, and the convergence tolerance it implies.

With independent Gaussian noise of σ pixels on each image coordinate, the normalised coordinates have
σ_x = σ/f_x, σ_y = σ/f_y, and to first order the features have the covariance Σ_s = J Σ_p Jᵀ, with
J = ∂s/∂(x_1, y_1, …, x_N, y_N) the features' Jacobian with respect to the image points. At convergence
the measured error ‖s − s*‖² then has the mean tr Σ_s (a generalised χ²), so no fixed tolerance below
√tr Σ_s can be met, however well the camera has converged.
"""

from __future__ import annotations

import math

import numpy as np

from vsrun.vision.features import FeatureSet

__all__ = ["points_jacobian", "feature_covariance", "noise_tolerance", "NOISE_FACTOR"]

NOISE_FACTOR = 2.0  # the bound admits twice the noise's mean squared error (see noise_tolerance)
_STEP = 1e-6  # central-difference step in normalised coordinates (5e-4 px at f = 415 px)


def points_jacobian(feature_set: FeatureSet, points: np.ndarray, depths: np.ndarray) -> np.ndarray:
    """J = ∂s/∂(x_1, y_1, …) (n, 2N) of the feature values (not their rows), by central differences of the
    feature map: used once per episode, for the noise covariance only (the interaction matrices are analytic).
    The chain rule J L_p = L (L_p the stacked rows of eq. 3) is its test."""
    xy = np.array(points, dtype=float)
    n = xy.size
    cols = []
    for i in range(n):
        lo, hi = xy.copy(), xy.copy()
        lo.flat[i] -= _STEP
        hi.flat[i] += _STEP
        s_hi = feature_set.evaluate(points=hi, depths=depths).s
        s_lo = feature_set.evaluate(points=lo, depths=depths).s
        cols.append((s_hi - s_lo) / (2.0 * _STEP))
    return np.stack(cols, axis=1)


def feature_covariance(J: np.ndarray, sigma_xy: tuple[float, float]) -> np.ndarray:
    """Σ_s = J Σ_p Jᵀ for independent noise of standard deviations (σ_x, σ_y) on every point's coordinates."""
    var = np.tile(np.square(np.asarray(sigma_xy, dtype=float)), J.shape[1] // 2)
    return (J * var) @ J.T


def noise_tolerance(tol: float, covariance: np.ndarray, factor: float = NOISE_FACTOR) -> float:
    """The error bound under noise: √(tol² + factor · tr Σ_s).

    At convergence ‖s − s*‖² ≈ ‖δs‖², whose mean is tr Σ_s and whose median is below its mean (a sum of
    weighted χ²₁ terms); the bound with factor 2 lies many standard deviations of a 50-step windowed median above
    its mean (docs/derivations.md, "Convergence under pixel noise"), while a true error ‖Δ‖ is flagged once
    ‖Δ‖² exceeds about tol² + tr Σ_s: the resolution the noise allows."""
    return math.sqrt(tol * tol + factor * float(np.trace(covariance)))
