"""A small dense QP per control step, solved by daqp (MIT; dual active set) through its own Python API:

    min ½ xᵀ H x + fᵀ x   s.t.   lb ≤ x ≤ ub,   G x ≤ h.

Buffers are preallocated for the largest problem; a step fills the first ``rows`` rows.
"""

from __future__ import annotations

import ctypes

import daqp
import numpy as np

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
        self._multipliers = np.zeros(n)
        self._views: dict[int, tuple[np.ndarray, ...]] = {}  # per row count: the slices daqp reads

    def solve(self, rows: int) -> bool:
        """Solve with the first ``rows`` rows of G, h; False when infeasible (or the solver failed). ``x``
        then holds the solution (a new array each solve: callers may keep it)."""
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
