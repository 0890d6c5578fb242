"""Damped pseudo-inverses by small solves (no SVD, no general ``pinv`` in the control loop).

For a wide task Jacobian A (m × n, m ≤ n) the right pseudo-inverse applied to b is
A⁺b = Aᵀ (A Aᵀ + λ² I)⁻¹ b, one m × m solve. The damping follows the usual singularity-robust rule
(Nakamura; Chiaverini 1997): λ = 0 while the smallest singular value σ_min of A is above ``eps``, and
λ² = λ_max² (1 − (σ_min/eps)²) below it, so the inverse stays exact away from singularities and
bounded near them. σ_min comes from the eigenvalues of the m × m Gram matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DampedPinv"]

try:
    # The gufuncs behind np.linalg.eigvalsh / np.linalg.solve, without their Python wrappers (type and
    # shape checks, errstate): 2-4x cheaper on the 3x3 and 6x6 Gram matrices of the control loop. They are
    # only ever given symmetric, positive definite float64 matrices here (undamped only when
    # σ_min ≥ eps > 0), so the wrappers' singular-matrix error handling is not needed.
    # tests/test_pinv.py checks them against the public functions; numpy without them falls back.
    from numpy.linalg import _umath_linalg as _ul

    _eigvalsh, _solve1, _solve = _ul.eigvalsh_lo, _ul.solve1, _ul.solve
except (ImportError, AttributeError):  # pragma: no cover - other numpy builds
    _ul = None
    _eigvalsh, _solve1, _solve = np.linalg.eigvalsh, np.linalg.solve, np.linalg.solve


def _spd_solve(gram: np.ndarray, b: np.ndarray) -> np.ndarray:
    """gram⁻¹ b for a symmetric positive definite float64 ``gram`` and b of shape (m,) or (m, r)."""
    if b.dtype != np.float64:
        b = b.astype(np.float64)
    return _solve1(gram, b) if b.ndim == 1 else _solve(gram, b)


@dataclass(frozen=True, slots=True)
class DampedPinv:
    """Singularity-robust right pseudo-inverse; ``eps`` and ``lambda_max`` in units of A's singular values."""

    eps: float = 0.005
    lambda_max: float = 0.05

    def damping(self, gram: np.ndarray) -> float:
        """λ² for the Gram matrix A Aᵀ (eigenvalues σ²)."""
        sigma_min_sq = max(float(_eigvalsh(gram)[0]), 0.0)
        eps_sq = self.eps * self.eps
        if sigma_min_sq >= eps_sq:
            return 0.0
        return self.lambda_max * self.lambda_max * (1.0 - sigma_min_sq / eps_sq)

    def solve(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """A⁺ b for a wide (or square) A and b of shape (m,) or (m, r): Aᵀ (A Aᵀ + λ² I)⁻¹ b."""
        gram = A @ A.T
        lam_sq = self.damping(gram)
        if lam_sq > 0.0:
            gram.flat[:: gram.shape[0] + 1] += lam_sq
        return A.T @ _spd_solve(gram, np.asarray(b))

    def solve_left(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """A⁺ b for a tall A (more rows than columns): (Aᵀ A + λ² I)⁻¹ Aᵀ b, least squares."""
        gram = A.T @ A
        lam_sq = self.damping(gram)
        if lam_sq > 0.0:
            gram.flat[:: gram.shape[0] + 1] += lam_sq
        return _spd_solve(gram, A.T @ np.asarray(b))

    def solve_task(self, L: np.ndarray, J: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(L J)⁺ b for a feature task L (n × 6) on a robot Jacobian J (6 × nq).

        With more features than camera DOF (stacked points), L J is tall and rank-deficient; then
        (L J)⁺ = J⁺ L⁺ (L of full column rank, J of full row rank): the camera velocity of eq. (4) by
        least squares, mapped to the joints. Otherwise the one small solve of :meth:`solve`.
        """
        if L.shape[0] > L.shape[1]:
            return self.solve(J, self.solve_left(L, b))
        return self.solve(L @ J, b)
