"""Field-of-view barriers, soft: every image coordinate within ``fov_detect_px`` of a border, h = its pixel
distance to the border minus ``fov_margin_px``. ṡ_point = L_point J q̇ (eq. 3), so ∂u/∂q = f_x (L_x J) and
∂v/∂q = f_y (L_y J)."""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.barriers import register
from vsrun.control.barriers.base import Barrier, BarrierRows
from vsrun.control.state import StepState
from vsrun.vision.camera import point_interaction_matrix

__all__ = ["FovBarrier"]


@register
class FovBarrier(Barrier):
    name = "fov"
    order = 2
    soft = True

    def __init__(self, params, ctx) -> None:
        self.params, self.camera = params.barriers, ctx.camera
        self.max_rows = 4 * ctx.n_points
        self._LJ, self._L_points = np.zeros((2 * ctx.n_points, ctx.nq)), np.zeros((2 * ctx.n_points, 6))

    def fill(self, state: StepState, rows: BarrierRows) -> None:
        p = self.params
        # ``state.fov_margin_px`` (the loop sets it with the points) tells first whether any coordinate is near
        # a border at all
        if state.fov_margin_px > p.fov_detect_px + p.fov_margin_px + 1e-6:
            return
        rows.n = _fov_rows(state.xy, state.Z, state.J, self.camera.intrinsics, p.fov_detect_px, p.fov_margin_px,
                           p.fov_gamma, rows.scalars, rows.jacobian, rows.n, self._L_points, self._LJ)


def _fov_rows_numpy(xy: np.ndarray, Z: np.ndarray, J: np.ndarray, intrinsics: np.ndarray, detect: float,
                    margin: float, gamma: float, scalars: np.ndarray, jacobian: np.ndarray, n: int,
                    L_points: np.ndarray, LJ: np.ndarray) -> int:
    """:func:`_fov_rows` in numpy (its reference)."""
    point_interaction_matrix(xy, Z, out=L_points)
    np.matmul(L_points, J, out=LJ)
    for i in range(xy.shape[0]):
        for c in range(2):
            scale, centre, size = intrinsics[c], intrinsics[2 + c], intrinsics[4 + c]
            u = scale * float(xy[i, c]) + centre
            to_low, to_high = u - margin, size - margin - u
            for sign, h in ((1.0, to_low), (-1.0, to_high)):
                if h < detect:
                    scalars[0, n], scalars[1, n], scalars[2, n] = h, 0.0, gamma
                    np.multiply(LJ[2 * i + c], sign * scale, out=jacobian[n])
                    n += 1
    return n


@jit.kernel("int64(float64[:, ::1], float64[::1], float64[:, ::1], float64[::1], float64, float64, float64, "
            "float64[:, ::1], float64[:, ::1], int64, float64[:, ::1], float64[:, ::1])", reference=_fov_rows_numpy,
            scratch=("L_points", "LJ"))
def _fov_rows(xy, Z, J, intrinsics, detect, margin, gamma, scalars, jacobian, n, L_points, LJ):
    """The rows of the coordinates near a border, L_x or L_y of eq. (3) times J, appended from row ``n``
    (``intrinsics`` = f_x, f_y, c_x, c_y, width, height; ``scalars`` = :attr:`BarrierRows.scalars`;
    ``L_points`` (2N, 6) and ``LJ`` (2N, nq) are scratch); returns the new row count."""
    nq = J.shape[1]
    for i in range(xy.shape[0]):
        x, y, z = xy[i, 0], xy[i, 1], Z[i]
        for c in range(2):
            scale, centre, size = intrinsics[c], intrinsics[2 + c], intrinsics[4 + c]
            u = scale * xy[i, c] + centre
            to_low, to_high = u - margin, size - margin - u
            if not (to_low < detect or to_high < detect):
                continue
            L = L_points[2 * i + c]
            if c == 0:
                L[0], L[1], L[2], L[3], L[4], L[5] = -1.0 / z, 0.0, x / z, x * y, -1.0 - x * x, y
            else:
                L[0], L[1], L[2], L[3], L[4], L[5] = 0.0, -1.0 / z, y / z, 1.0 + y * y, -(x * y), -x
            for sign, h in ((1.0, to_low), (-1.0, to_high)):
                if h < detect:
                    scalars[0, n], scalars[1, n], scalars[2, n] = h, 0.0, gamma
                    for j in range(nq):
                        jacobian[n, j] = (L[0] * J[0, j] + L[1] * J[1, j] + L[2] * J[2, j] + L[3] * J[3, j]
                                          + L[4] * J[4, j] + L[5] * J[5, j]) * (sign * scale)
                    n += 1
    return n
