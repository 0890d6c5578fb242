"""First-order barriers h(q, t) ≥ 0 of the control step, as linear rows on q̇.

A barrier keeps ḣ ≥ −γ h, i.e. −(∂h/∂q) q̇ ≤ γ h + ∂h/∂t; over one control period Δt it keeps
h_{k+1} ≥ (1 − γΔt) h_k, which needs γΔt ≤ 1 (checked by the controllers that use barriers).

- obstacle (velocity damper, Faverjon–Tournassoud; NEO with the obstacle velocity): every capsule within
  ``detect_m`` of an obstacle, h = d − d_s, ∂h/∂q = n̂ᵀ J_P (eq. 22), ∂h/∂t = −n̂ᵀ v_obs (n̂ from the obstacle
  towards the robot point, eq. 21). d_s is a protective separation distance built like ISO/TS 15066's S_p
  (:func:`separation_distance`): ρ2 + ``margin_m`` + the obstacle's approach speed over what the controller
  cannot see + the motion an acceleration adds over it + the sensing uncertainty; with the ``sp_*`` terms at
  0 (the default) it is ρ2 + ``margin_m``;
- environment: every capsule within ``env_detect_m`` of a box of the scene (table, floor), h = its
  surface distance − ``env_margin_m``, ∂h/∂q = nᵀ J at the closest axis point;
- field of view: every image coordinate within ``fov_detect_px`` of a border, h = its pixel distance to
  the border minus ``fov_margin_px``, ∂h/∂q through the point interaction matrix (eq. 3) and J; soft;
- joint position limits as bounds on q̇ (with the speed limits): :func:`joint_bounds`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun import jit
from vsrun.control.state import StepState
from vsrun.errors import ConfigError
from vsrun.safety.environment import Box, BoxDistances
from vsrun.vision.camera import PinholeCamera, point_interaction_matrix

__all__ = ["OBSTACLE", "ENVIRONMENT", "FOV", "BarrierParams", "BarrierRows", "separation_terms",
           "obstacle_barriers", "environment_barriers", "fov_barriers", "joint_bounds", "BarrierSet"]

OBSTACLE, ENVIRONMENT, FOV = 0, 1, 2  # row kinds


@dataclass(frozen=True, slots=True)
class BarrierParams:
    """Barrier settings (m, 1/s, px, rad). Defaults: d_s = ρ2 + 1 cm, γΔt = 0.1 at 100 Hz."""

    detect_m: float = 0.3
    margin_m: float = 0.01
    gamma: float = 10.0
    env_detect_m: float = 0.15
    env_margin_m: float = 0.005
    env_gamma: float = 10.0
    fov_detect_px: float = 120.0
    fov_margin_px: float = 10.0
    fov_gamma: float = 5.0
    joint_margin_rad: float = 0.02
    joint_gamma: float = 10.0
    # the protective separation distance (ISO/TS 15066 S_p, docs/safety.md): T = sp_age × the age of the obstacle
    # reading (its latency) + sp_periods control periods + sp_reaction_s of the robot
    sp_age: float = 0.0  # share of the reading's age in T (1: all of it)
    sp_periods: float = 0.0  # control periods in T (1: the oracle's velocity is one period old)
    sp_reaction_s: float = 0.0  # s, the robot's reaction (its velocity servo's lag)
    sp_accel_mps2: float = 0.0  # m/s², the largest obstacle acceleration assumed: ½ a T² in d_s
    sp_sigma: float = 0.0  # standard deviations of the sensed position (and of the speed over T) in d_s

    def __post_init__(self) -> None:
        for key in ("detect_m", "env_detect_m", "fov_detect_px", "gamma", "env_gamma", "fov_gamma", "joint_gamma"):
            if not getattr(self, key) > 0.0:
                raise ConfigError(f"controller.barriers.{key} must be positive, got {getattr(self, key)}")
        for key in ("margin_m", "env_margin_m", "fov_margin_px", "joint_margin_rad", "sp_age", "sp_periods",
                    "sp_reaction_s", "sp_accel_mps2", "sp_sigma"):
            if getattr(self, key) < 0.0:
                raise ConfigError(f"controller.barriers.{key} must be >= 0, got {getattr(self, key)}")

    def check_period(self, dt: float) -> None:
        """γΔt ≤ 1 for every barrier gain: otherwise the discrete barrier promises nothing."""
        for key in ("gamma", "env_gamma", "fov_gamma", "joint_gamma"):
            if getattr(self, key) * dt > 1.0:
                raise ConfigError(f"controller.barriers.{key}: γ·Δt = {getattr(self, key) * dt:g} > 1 at the "
                                  f"control period {dt:g} s")


@dataclass(slots=True)
class BarrierRows:
    """Preallocated rows h ≥ 0: value h, Jacobian ∂h/∂q, time derivative ∂h/∂t, gain γ, kind, and for an
    obstacle row the pair (obstacle, capsule) it belongs to; ``n`` rows in use."""

    value: np.ndarray
    jacobian: np.ndarray
    rate: np.ndarray
    gain: np.ndarray
    kind: np.ndarray
    pair: np.ndarray  # (max_rows, 2) int
    scalars: np.ndarray  # (3, max_rows): value, rate and gain are its rows (one argument for the kernels)
    n: int = 0

    @classmethod
    def allocate(cls, max_rows: int, nq: int) -> BarrierRows:
        scalars = np.zeros((3, max_rows))
        return cls(value=scalars[0], jacobian=np.zeros((max_rows, nq)), rate=scalars[1], gain=scalars[2],
                   kind=np.zeros(max_rows, dtype=np.int64), pair=np.zeros((max_rows, 2), dtype=np.int64),
                   scalars=scalars)

    def clear(self) -> None:
        self.n = 0

    def _next(self, value: float, rate: float, gain: float, kind: int) -> np.ndarray:
        i = self.n
        self.value[i], self.rate[i], self.gain[i], self.kind[i] = value, rate, gain, kind
        self.n = i + 1
        return self.jacobian[i]

    def constraint(self, G: np.ndarray, h: np.ndarray, slack: float | None = None) -> None:
        """Fill ``G x ≤ h`` (first ``n`` rows): G = −∂h/∂q, h = γ h + ∂h/∂t. With ``slack``, G has one column
        more, for a slack variable: ``slack`` on the FOV rows, 0 on the others."""
        n = self.n
        if n == 0:
            return
        if _constraint_kernel is not None:
            try:
                return _constraint_kernel(self.scalars, self.jacobian, self.kind, n, 0.0 if slack is None else slack,
                                          G, h)
            except jit.Mismatch:  # not the arrays the signature takes: numpy takes any
                pass
        nq = self.jacobian.shape[1]
        np.negative(self.jacobian[:n], out=G[:n, :nq])
        np.multiply(self.gain[:n], self.value[:n], out=h[:n])
        h[:n] += self.rate[:n]
        if slack is not None:
            G[:n, nq] = np.where(self.kind[:n] == FOV, slack, 0.0)


@jit.kernel("void(float64[:, ::1], float64[:, ::1], int64[::1], int64, float64, float64[:, ::1], float64[::1])")
def _constraint_kernel(scalars, jacobian, kind, n, slack, G, h):
    """:meth:`BarrierRows.constraint` in one pass over the rows (a slack column when G has one more)."""
    nq = jacobian.shape[1]
    for i in range(n):
        for j in range(nq):
            G[i, j] = -jacobian[i, j]
        if G.shape[1] > nq:
            G[i, nq] = slack if kind[i] == FOV else 0.0
        h[i] = scalars[2, i] * scalars[0, i] + scalars[1, i]


def separation_terms(state: StepState, p: BarrierParams, rho2: float) -> tuple[float, float]:
    """(d_0, T) of the protective separation distance d_s = d_0 + max(0, n̂ᵀ v_obs) T of every pair (S_p of
    ISO/TS 15066 read for a velocity damper, docs/safety.md):

    - T = a τ + n Δt + T_r: the age τ of the obstacle reading (the sensor's latency and sampling; 0 for the
      oracle) times ``sp_age``, ``sp_periods`` control periods Δt, the robot's reaction ``sp_reaction_s``
      (S_h = v_h T);
    - d_0 = ρ2 + ``margin_m`` + ½ a_max T² (an acceleration ``sp_accel_mps2`` over T) + k (σ_p + σ_v T) (the
      sensed position's and speed's standard deviations σ_p, σ_v, ``sp_sigma`` = k of them: Z_d)."""
    T = p.sp_age * state.obstacle_age_s + p.sp_periods * state.dt + p.sp_reaction_s
    d_0 = rho2 + p.margin_m
    if p.sp_accel_mps2 > 0.0 or p.sp_sigma > 0.0:  # only then: d_0 stays ρ2 + margin to the last bit
        d_0 += 0.5 * p.sp_accel_mps2 * T * T + p.sp_sigma * (state.obstacle_position_std
                                                           + state.obstacle_speed_std * T)
    return d_0, T


def obstacle_barriers(state: StepState, p: BarrierParams, rho2: float, rows: BarrierRows) -> None:
    """Velocity dampers on every obstacle × capsule pair within ``detect_m``; ḣ = n̂ᵀ(J_P q̇ − v_obs), h = d − d_s
    (:func:`separation_terms`)."""
    # nothing within reach of any obstacle's closest pair (over a few numbers, Python's min beats numpy's)
    if not min(state.distances.tolist(), default=np.inf) < p.detect_m:
        return
    pairs = state.pairs
    d_s, T = separation_terms(state, p, rho2)
    if _obstacle_rows_kernel is not None:
        start = rows.n
        try:
            rows.n = _obstacle_rows_kernel(pairs.surface, pairs.normal, state.obstacle_velocity, p.detect_m, d_s,
                                           T, p.gamma, rows.scalars, rows.kind, rows.pair, start)
        except jit.Mismatch:  # not the arrays the signature takes: numpy takes any
            pass
        else:
            for i, (m, k) in enumerate(rows.pair[start: rows.n].tolist(), start):  # ∂h/∂q = n̂ᵀ J_P
                np.matmul(pairs.normal[m, k], state.pair_jacobian(m, k), out=rows.jacobian[i])
            return
    for m, k in zip(*np.nonzero(pairs.surface < p.detect_m), strict=True):
        m, k = int(m), int(k)
        n = pairs.normal[m, k]
        rows.pair[rows.n] = m, k
        rate = -float(n @ state.obstacle_velocity[m])
        jac = rows._next(float(pairs.surface[m, k]) - (d_s + max(0.0, -rate) * T), rate, p.gamma, OBSTACLE)
        np.matmul(n, state.pair_jacobian(m, k), out=jac)


@jit.kernel("int64(float64[:, ::1], float64[:, :, ::1], float64[:, ::1], float64, float64, float64, float64, "
            "float64[:, ::1], int64[::1], int64[:, ::1], int64)")
def _obstacle_rows_kernel(surface, normal, velocity, detect, d_s, T, gamma, scalars, kind, pair, n):
    """The scalars of :func:`obstacle_barriers` (h = d − d_0 − max(0, n̂ᵀ v_obs) T, ∂h/∂t = −n̂ᵀ v_obs) and the pair
    of every obstacle × capsule pair within ``detect``, appended from row ``n``, obstacle by obstacle; the new
    count."""
    for m in range(surface.shape[0]):
        for k in range(surface.shape[1]):
            if surface[m, k] < detect:
                rate = -(normal[m, k, 0] * velocity[m, 0] + normal[m, k, 1] * velocity[m, 1]
                         + normal[m, k, 2] * velocity[m, 2])
                scalars[0, n] = surface[m, k] - (d_s + max(0.0, -rate) * T)
                scalars[1, n], scalars[2, n] = rate, gamma
                kind[n], pair[n, 0], pair[n, 1] = OBSTACLE, m, k
                n += 1
    return n


def environment_barriers(state: StepState, boxes: BoxDistances, p: BarrierParams, rows: BarrierRows,
                         point_jac: np.ndarray) -> None:
    """Capsule–box barriers against every box of the environment within ``env_detect_m``: ḣ = nᵀ J q̇ at the
    closest axis point (n from the box towards the capsule)."""
    robot = state.robot
    fixed_axis = robot.capsule_fixed_axis
    for b, k in boxes.update(state.ends, robot.capsule_radii, reach=p.env_detect_m):
        i = fixed_axis[k]
        if i >= 0:  # a capsule turning about e_i only (link 1) has row i of J_P exactly 0
            n = boxes.normal[b, k].tolist()
            if n[i - 1] == 0.0 and n[i - 2] == 0.0:  # n ∥ e_i (link 1 over the floor): nᵀ J_P = 0 exactly
                continue  # the test below would drop it; J_P need not be computed
        robot.point_jacobian(k, boxes.point[b, k], out=point_jac)
        g = np.matmul(boxes.normal[b, k], point_jac, out=rows.jacobian[rows.n])  # the next row, if kept
        if g @ g < 1e-12:  # a part the joints cannot move along n (link 1 over the floor): no constraint
            continue
        rows._next(float(boxes.distance[b, k]) - p.env_margin_m, 0.0, p.env_gamma, ENVIRONMENT)


def fov_barriers(state: StepState, camera: PinholeCamera, p: BarrierParams, rows: BarrierRows,
                 LJ: np.ndarray, L_points: np.ndarray) -> None:
    """Per image coordinate near a border: h = distance to the border (px) − ``fov_margin_px``.

    ṡ_point = L_point J q̇ (eq. 3), so ∂u/∂q = f_x (L_x J) and ∂v/∂q = f_y (L_y J). ``LJ`` (2N, nq) and
    ``L_points`` (2N, 6) are buffers. ``state.fov_margin_px`` (the loop sets it with the points) tells first
    whether any coordinate is near a border at all."""
    if state.fov_margin_px > p.fov_detect_px + p.fov_margin_px + 1e-6:  # every point far from every border
        return
    xy = state.xy
    if _fov_rows_kernel is not None:
        try:
            rows.n = _fov_rows_kernel(xy, state.Z, state.J, camera.intrinsics, p.fov_detect_px, p.fov_margin_px,
                                      p.fov_gamma, rows.scalars, rows.jacobian, rows.kind, rows.n)
            return
        except jit.Mismatch:  # not the arrays the signature takes: numpy takes any
            pass
    point_interaction_matrix(xy, state.Z, out=L_points)
    np.matmul(L_points, state.J, out=LJ)
    scale = (camera.fx, camera.fy)
    centre = (camera.cx, camera.cy)
    size = (camera.width, camera.height)
    for i in range(xy.shape[0]):
        for c in range(2):
            u = scale[c] * float(xy[i, c]) + centre[c]
            to_low, to_high = u - p.fov_margin_px, size[c] - p.fov_margin_px - u
            if to_low < p.fov_detect_px:
                np.multiply(LJ[2 * i + c], scale[c], out=rows._next(to_low, 0.0, p.fov_gamma, FOV))
            if to_high < p.fov_detect_px:
                np.multiply(LJ[2 * i + c], -scale[c], out=rows._next(to_high, 0.0, p.fov_gamma, FOV))


@jit.kernel("int64(float64[:, ::1], float64[::1], float64[:, ::1], float64[::1], float64, float64, float64, "
            "float64[:, ::1], float64[:, ::1], int64[::1], int64)")
def _fov_rows_kernel(xy, Z, J, intrinsics, detect, margin, gamma, scalars, jacobian, kind, n):
    """:func:`fov_barriers` in loops (tests/test_barriers.py checks it equal): the rows of the coordinates near
    a border, L_x or L_y of eq. (3) times J, appended from row ``n`` (``intrinsics`` = f_x, f_y, c_x, c_y,
    width, height; ``scalars`` = :attr:`BarrierRows.scalars`); returns the new row count."""
    nq = J.shape[1]
    L = np.empty(6)
    for i in range(xy.shape[0]):
        x, y, z = xy[i, 0], xy[i, 1], Z[i]
        for c in range(2):
            scale, centre, size = intrinsics[c], intrinsics[2 + c], intrinsics[4 + c]
            u = scale * xy[i, c] + centre
            to_low, to_high = u - margin, size - margin - u
            if not (to_low < detect or to_high < detect):
                continue
            if c == 0:
                L[0], L[1], L[2], L[3], L[4], L[5] = -1.0 / z, 0.0, x / z, x * y, -1.0 - x * x, y
            else:
                L[0], L[1], L[2], L[3], L[4], L[5] = 0.0, -1.0 / z, y / z, 1.0 + y * y, -(x * y), -x
            for sign, h in ((1.0, to_low), (-1.0, to_high)):
                if h < detect:
                    scalars[0, n], scalars[1, n], scalars[2, n], kind[n] = h, 0.0, gamma, FOV
                    for j in range(nq):
                        jacobian[n, j] = (L[0] * J[0, j] + L[1] * J[1, j] + L[2] * J[2, j] + L[3] * J[3, j]
                                          + L[4] * J[4, j] + L[5] * J[5, j]) * (sign * scale)
                    n += 1
    return n


def joint_bounds(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, qd_max: np.ndarray, p: BarrierParams,
                 lb: np.ndarray, ub: np.ndarray) -> None:
    """Speed limits and joint-limit barriers as bounds: ±q̇ ≤ γ_q (distance to the limit − margin), never
    tighter than 0 towards a limit already crossed by drift (the barrier then only forbids going further)."""
    if _joint_bounds_kernel is not None:
        try:
            return _joint_bounds_kernel(q, q_min, q_max, qd_max, p.joint_margin_rad, p.joint_gamma, lb, ub)
        except jit.Mismatch:  # not the arrays the signature takes: numpy takes any
            pass
    np.subtract(q_max - p.joint_margin_rad, q, out=ub)
    ub *= p.joint_gamma
    np.maximum(ub, 0.0, out=ub)
    np.minimum(ub, qd_max, out=ub)
    np.subtract(q_min + p.joint_margin_rad, q, out=lb)
    lb *= p.joint_gamma
    np.minimum(lb, 0.0, out=lb)
    np.maximum(lb, -qd_max, out=lb)


@jit.kernel("void(float64[::1], float64[::1], float64[::1], float64[::1], float64, float64, float64[::1], "
            "float64[::1])")
def _joint_bounds_kernel(q, q_min, q_max, qd_max, margin, gamma, lb, ub):
    """:func:`joint_bounds` joint by joint (the same operations in the same order)."""
    for i in range(q.shape[0]):
        ub[i] = min(max(((q_max[i] - margin) - q[i]) * gamma, 0.0), qd_max[i])
        lb[i] = max(min(((q_min[i] + margin) - q[i]) * gamma, 0.0), -qd_max[i])


class BarrierSet:
    """The barriers of one controller with their buffers: fills :class:`BarrierRows` from a step state."""

    def __init__(self, params: BarrierParams, rho2: float, nq: int, n_obstacles: int, n_capsules: int,
                 n_points: int, boxes: list[Box], camera: PinholeCamera) -> None:
        self.params, self.rho2, self.camera = params, rho2, camera
        self.boxes = BoxDistances(boxes, n_capsules)
        max_rows = n_obstacles * n_capsules + n_capsules * len(boxes) + 4 * n_points
        self.rows = BarrierRows.allocate(max_rows, nq)
        self._point_jac = np.zeros((3, nq))
        self._LJ, self._L_points = np.zeros((2 * n_points, nq)), np.zeros((2 * n_points, 6))

    def fill(self, state: StepState, obstacles: bool = True, environment: bool = True, fov: bool = True) -> BarrierRows:
        rows = self.rows
        rows.clear()
        if obstacles:
            obstacle_barriers(state, self.params, self.rho2, rows)
        if environment:
            environment_barriers(state, self.boxes, self.params, rows, self._point_jac)
        if fov:
            fov_barriers(state, self.camera, self.params, rows, self._LJ, self._L_points)
        return rows
