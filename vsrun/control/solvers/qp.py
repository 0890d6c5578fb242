"""A small dense QP per control step, solved by daqp (MIT; dual active set) through its own Python API:

    min ½ xᵀ H x + fᵀ x   s.t.   lb ≤ x ≤ ub,   G x ≤ h.

Buffers are preallocated for the largest problem; a step fills the first ``rows`` rows.

Most steps constrain nothing: the unconstrained minimiser −H⁻¹f keeps every bound and row, and is then the
solution. With the compiled kernels that case is one Cholesky solve and a check instead of daqp's call
(most of whose cost is its Python wrapper: buffer conversions, result arrays and dict); daqp solves the
others. ``VSRUN_JIT=0`` calls daqp on every step.
"""

from __future__ import annotations

import ctypes

import daqp
import numpy as np

from vsrun import jit

__all__ = ["DenseQP"]

_INF = 1e30  # daqp's "no bound"


class DenseQP:
    """``n`` variables, at most ``max_rows`` inequality rows; fill H, f, lb, ub, G, h, then :meth:`solve`."""

    def __init__(self, n: int, max_rows: int) -> None:
        self.n = n
        self.H = np.zeros((n, n))
        self.f = np.zeros(n)
        self.G = np.zeros((max_rows, n))
        self._upper = np.zeros(n + max_rows)
        self._lower = np.full(n + max_rows, -_INF)
        self._sense = np.zeros(n + max_rows, dtype=ctypes.c_int)
        self.ub = self._upper[:n]  # views: filling them fills daqp's bound vectors
        self.lb = self._lower[:n]
        self.h = self._upper[n:]
        self.x = np.zeros(n)
        self._multipliers = self._inactive = np.zeros(n + max_rows)  # never written: no row active
        self._views: dict[int, tuple[np.ndarray, ...]] = {}  # per row count: the slices daqp reads

    def solve(self, rows: int) -> bool:
        """Solve with the first ``rows`` rows of G, h; False when infeasible (or the solver failed). ``x``
        then holds the solution (a new array each solve: callers may keep it)."""
        x = _unconstrained(self.H, self.f, self.G, self._upper, self._lower, rows)
        if x.shape[0]:
            self.x, self._multipliers = x, self._inactive
            return True
        views = self._views.get(rows)
        if views is None:  # slicing costs more than the lookup; a step has one of few row counts
            n = self.n
            views = self._views[rows] = (self.G[:rows], self._upper[: n + rows], self._lower[: n + rows],
                                         self._sense[: n + rows])
        x, _, flag, info = daqp.solve(self.H, self.f, *views)
        if flag < 1:
            return False
        self.x, self._multipliers = x, info["lam"]
        return True

    def active_rows(self, rows: int, tol: float = 1e-9) -> int:
        """Inequality rows (not bounds) with a nonzero multiplier at the last solution."""
        if rows == 0:
            return 0
        return int(np.count_nonzero(np.abs(self._multipliers[self.n: self.n + rows]) > tol))


def _unconstrained_numpy(H, f, G, upper, lower, rows):
    """The reference of :func:`_unconstrained`: an empty array, every QP left to daqp."""
    return np.empty(0)


@jit.kernel("float64[::1](float64[:, ::1], float64[::1], float64[:, ::1], float64[::1], float64[::1], int64)",
            reference=_unconstrained_numpy)
def _unconstrained(H, f, G, upper, lower, rows):
    """The minimiser of ½ xᵀHx + fᵀx (Cholesky H = LLᵀ, then two triangular solves) when it keeps every bound
    and the first ``rows`` rows of G x ≤ h (``upper`` = the bounds' upper ends, then h): the QP's solution,
    as daqp finds it (tests/test_solvers.py checks it equal). Else, or when H is not positive definite, an
    empty array: daqp decides."""
    n = f.shape[0]
    L = np.zeros((n, n))
    for j in range(n):
        d = H[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        if not d > 0.0:
            return np.empty(0)
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    x = np.empty(n)
    for i in range(n):  # L y = −f
        s = -f[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    for i in range(n):
        if not lower[i] <= x[i] <= upper[i]:
            return np.empty(0)
    for r in range(rows):
        s = 0.0
        for j in range(n):
            s += G[r, j] * x[j]
        if not s <= upper[n + r]:
            return np.empty(0)
    return x
