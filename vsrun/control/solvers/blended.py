"""Eq. (24) in the equivalent blended form

    q̇ = (1 − ν2) (L̂J)⁺ ṡ_com + ν2 [(L̂1J)⁺ ṡ_com-1 + N q̇_free],

which equals the printed expression whenever L̂1J has full row rank: (L̂J)⁺ [ṡ_com-1; (L̂2J)(L̂1J)⁺ ṡ_com-1]
= (L̂1J)⁺ ṡ_com-1, because that vector lies in the row space of L̂J and reproduces both partitions
(tests/test_law.py checks it against the literal eq. 24). The blend also applies to sets whose kept task
is not a row subset of the full one (``points``: the centroid/variance of eqs. 12–17), as section III.D
suggests for other feature vectors. N = I − (L̂1J)⁺(L̂1J) is eq. (26), applied without forming it.
"""

from __future__ import annotations

import numpy as np

from vsrun.control.pinv import DampedPinv

__all__ = ["blended_eq24", "null_space_projector"]


def blended_eq24(full_qd: np.ndarray, L1: np.ndarray, J: np.ndarray, s1_com: np.ndarray, q_free: np.ndarray,
                 nu2: float, pinv: DampedPinv, out: np.ndarray | None = None) -> np.ndarray:
    """(1 − ν2) ``full_qd`` + ν2 [(A1)⁺ s1_com + (I − A1⁺A1) q_free], A1 = L̂1J, with ``full_qd`` = (L̂J)⁺ ṡ_com;
    into ``out`` if given."""
    qd = np.multiply(full_qd, 1.0 - nu2, out=out)
    # One solve for both (L̂1J)⁺ ṡ_com-1 and (L̂1J)⁺ (L̂1J) q_free, i.e. N q_free of eq. (26).
    qd += nu2 * pinv.solve_task_null(L1, J, s1_com, q_free)
    return qd


def null_space_projector(A: np.ndarray, pinv: DampedPinv) -> np.ndarray:
    """N = I − A⁺A (eq. 26). Only for tests and analysis: the law applies it without forming N."""
    return np.eye(A.shape[1]) - pinv.solve(A, A)
