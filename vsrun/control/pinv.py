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

from vsrun import jit

__all__ = ["DampedPinv", "fixed_damped_solve"]

# Compiled (vsrun.jit): the task solve for small dense L J, tested equal to the numpy methods below
# (tests/test_pinv.py). Undamped is decided by a Cholesky factorisation of gram − eps² I (it exists iff
# σ_min² > eps², the rule of DampedPinv.damping), so the eigenvalues are needed only inside the damping band.
# Plain loops: numba's ``@`` would need SciPy's BLAS, which is not a dependency.


@jit.helper
def _cholesky(G):
    """In-place lower Cholesky factor of the symmetric G; False if G is not positive definite."""
    m = G.shape[0]
    for j in range(m):
        d = G[j, j]
        for k in range(j):
            d -= G[j, k] * G[j, k]
        if not d > 0.0:
            return False
        d = np.sqrt(d)
        G[j, j] = d
        for i in range(j + 1, m):
            v = G[i, j]
            for k in range(j):
                v -= G[i, k] * G[j, k]
            G[i, j] = v / d
    return True


@jit.helper
def _matmul_tn(A, B):
    """Aᵀ B."""
    n, p, r = A.shape[0], A.shape[1], B.shape[1]
    out = np.zeros((p, r))
    for k in range(n):
        for i in range(p):
            a = A[k, i]
            for j in range(r):
                out[i, j] += a * B[k, j]
    return out


@jit.helper
def _gram_solve(A, B, eps_sq, lam_sq):
    """(A⁺ B, λ²) for B (m, r): :meth:`DampedPinv.solve`.
    With ``lam_sq`` < 0 the damping is 0 if gram − eps² I is positive definite, else the result is
    (empty, −1) and the caller computes λ² from the eigenvalues and calls again with it."""
    m, n = A.shape
    G = np.empty((m, m))
    for i in range(m):
        for j in range(i + 1):
            v = 0.0
            for k in range(n):
                v += A[i, k] * A[j, k]
            G[i, j] = G[j, i] = v
    if lam_sq < 0.0:
        T = G.copy()
        for i in range(m):
            T[i, i] -= eps_sq
        if not _cholesky(T):
            return np.empty((0, 0)), -1.0
        lam_sq = 0.0
    for i in range(m):
        G[i, i] += lam_sq
    _cholesky(G)  # positive definite: σ_min² > eps² undamped, else λ² > 0 added
    Y = B.copy()
    for c in range(Y.shape[1]):  # forward and back substitution with the factor
        for i in range(m):
            v = Y[i, c]
            for k in range(i):
                v -= G[i, k] * Y[k, c]
            Y[i, c] = v / G[i, i]
        for i in range(m - 1, -1, -1):
            v = Y[i, c]
            for k in range(i + 1, m):
                v -= G[k, i] * Y[k, c]
            Y[i, c] = v / G[i, i]
    return _matmul_tn(A, Y), lam_sq


def _task_numpy(pinv, L, J, b, q, out, eps_sq, lam_sq, scale):
    """The reference of :func:`_task` (``pinv``: the :class:`DampedPinv`): A = L J, then :meth:`DampedPinv.solve`
    of b (and of A q for the null space) in numpy, with the kernel's contract for λ²."""
    A = L @ J
    gram = A @ A.T
    if lam_sq < 0.0:
        if pinv.damping(gram) > 0.0:
            return -1.0  # inside the damping band: the caller gives λ²
        lam_sq = 0.0
    elif lam_sq > 0.0:
        gram.flat[:: gram.shape[0] + 1] += lam_sq  # the diagonal, in place
    if q.shape[0]:
        rhs = np.empty((A.shape[0], 2))
        rhs[:, 0] = b
        rhs[:, 1] = A @ q
        sol = A.T @ np.linalg.solve(gram, rhs)
        np.multiply(sol[:, 0] + (q - sol[:, 1]), scale, out=out)
    else:
        np.multiply(A.T @ np.linalg.solve(gram, np.asarray(b)), scale, out=out)
    return lam_sq


@jit.kernel("float64(float64[:, :], float64[:, :], float64[::1], float64[::1], float64[::1], float64, float64, "
            "float64)", reference=_task_numpy, context=True)
def _task(L, J, b, q, out, eps_sq, lam_sq, scale):
    """:meth:`DampedPinv.solve_task` (``q`` empty) or :meth:`DampedPinv.solve_task_null` of a wide L J, times
    ``scale``, into ``out``, without forming L J in numpy: one dispatch for the product, the solve and the
    null-space projection. Returns λ², or −1 (``out`` untouched) inside the damping band, as
    :func:`_gram_solve`."""
    m, nq = L.shape[0], J.shape[1]
    A = np.zeros((m, nq))
    for i in range(m):
        for k in range(J.shape[0]):
            a = L[i, k]
            for j in range(nq):
                A[i, j] += a * J[k, j]
    null = q.shape[0] > 0
    B = np.empty((m, 2 if null else 1))
    for i in range(m):
        B[i, 0] = b[i]
        if null:  # second right-hand side A q: its solution is q's component in the row space of A
            v = 0.0
            for j in range(nq):
                v += A[i, j] * q[j]
            B[i, 1] = v
    X, lam_sq = _gram_solve(A, B, eps_sq, lam_sq)
    if lam_sq < 0.0:
        return lam_sq
    for j in range(nq):
        out[j] = (X[j, 0] + (q[j] - X[j, 1]) if null else X[j, 0]) * scale
    return lam_sq


_NO_NULL = np.empty(0)  # the q of a plain task solve


def fixed_damped_solve(A: np.ndarray, b: np.ndarray, lam_sq: float) -> np.ndarray:
    """Aᵀ (A Aᵀ + λ² I)⁻¹ b for a wide A, b of shape (m,) and a fixed damping λ² > 0 (the planners' lever)."""
    gram = A @ A.T
    gram.flat[:: gram.shape[0] + 1] += lam_sq  # the diagonal, in place
    return A.T @ np.linalg.solve(gram, b)


@dataclass(frozen=True, slots=True)
class DampedPinv:
    """Singularity-robust right pseudo-inverse; ``eps`` and ``lambda_max`` in units of A's singular values."""

    eps: float = 0.005
    lambda_max: float = 0.05

    def damping(self, gram: np.ndarray) -> float:
        """λ² for the Gram matrix A Aᵀ (eigenvalues σ²)."""
        sigma_min_sq = max(float(np.linalg.eigvalsh(gram)[0]), 0.0)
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
        return A.T @ np.linalg.solve(gram, np.asarray(b))

    def solve_left(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """A⁺ b for a tall A (more rows than columns): (Aᵀ A + λ² I)⁻¹ Aᵀ b, least squares."""
        gram = A.T @ A
        lam_sq = self.damping(gram)
        if lam_sq > 0.0:
            gram.flat[:: gram.shape[0] + 1] += lam_sq
        return np.linalg.solve(gram, A.T @ np.asarray(b))

    def solve_task(self, L: np.ndarray, J: np.ndarray, b: np.ndarray, out: np.ndarray | None = None,
                   scale: float = 1.0) -> np.ndarray:
        """(L J)⁺ b for a feature task L (n × 6) on a robot Jacobian J (6 × nq), times ``scale`` (a task's weight,
        e.g. 1 − ν2 in eq. 24, applied as the solution is written), into ``out`` if given.

        With more features than camera DOF (stacked points), L J is tall and rank-deficient; then
        (L J)⁺ = J⁺ L⁺ (L of full column rank, J of full row rank): the camera velocity of eq. (4) by
        least squares, mapped to the joints. Otherwise the one small solve of :meth:`solve`.
        """
        if L.shape[0] <= L.shape[1]:
            return self._task(L, J, b, _NO_NULL, out, scale)
        x = self.solve(J, self.solve_left(L, b))
        if out is None:
            return x * scale if scale != 1.0 else x
        np.multiply(x, scale, out=out)
        return out

    def solve_task_null(self, L: np.ndarray, J: np.ndarray, b: np.ndarray, q: np.ndarray) -> np.ndarray:
        """(L J)⁺ b + (I − (L J)⁺ (L J)) q for a wide L J: the task and ``q`` projected onto its null space
        (N of eq. 26, not formed), with one solve for both right-hand sides."""
        return self._task(L, J, b, q, None, 1.0)

    def _task(self, L: np.ndarray, J: np.ndarray, b: np.ndarray, q: np.ndarray, out: np.ndarray | None,
              scale: float) -> np.ndarray:
        if out is None:
            out = np.empty(J.shape[1])
        eps_sq = self.eps * self.eps
        if _task(self, L, J, b, q, out, eps_sq, -1.0, scale) < 0.0:  # in the damping band: λ² from the eigenvalues
            A = L @ J
            _task(self, L, J, b, q, out, eps_sq, self.damping(A @ A.T), scale)
        return out
