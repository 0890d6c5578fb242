"""The safe-interaction control law (eqs. 24–28) and the baselines it is compared with.

All controllers map the same inputs (features, their estimated interaction matrices, the camera Jacobian,
the robot–obstacle proximities) to a joint-velocity command; speed and position limits are applied
afterwards by the robot's velocity interface (:mod:`vsrun.robot.limits`).

Eq. (24) is computed in the equivalent blended form

    q̇ = (1 − ν2) (L̂J)⁺ ṡ_com + ν2 [(L̂1J)⁺ ṡ_com-1 + N q̇_rep],

which equals the printed expression whenever L̂1J has full row rank: (L̂J)⁺ [ṡ_com-1; (L̂2J)(L̂1J)⁺ ṡ_com-1]
= (L̂1J)⁺ ṡ_com-1, because that vector lies in the row space of L̂J and reproduces both partitions
(tests/test_law.py checks it against the literal eq. 24). The blend also applies to sets whose kept task
is not a row subset of the full one (``points``: the centroid/variance of eqs. 12–17), as section III.D
suggests for other feature vectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from vsrun.control.pinv import DampedPinv
from vsrun.errors import ConfigError
from vsrun.safety.proximity import ProximityParams, nu
from vsrun.safety.repulsion import RepulsionParams, joint_repulsion, repulsive_velocity

__all__ = ["CONTROLLER_KINDS", "NEGLIGIBLE_NU", "Gains", "ControllerParams", "TaskInput", "ControlOutput",
           "SafeServoController", "null_space_projector", "negligible_beyond"]

CONTROLLER_KINDS = ("paper", "ibvs", "abandon", "additive")
# A ν below this scales its term (repulsion, kept task) to rounding level of the command: the term is skipped.
NEGLIGIBLE_NU = 1e-12


def negligible_beyond(p: ProximityParams, eps: float = NEGLIGIBLE_NU) -> float:
    """The distance beyond which ν(d) of eq. (20) is below ``eps``: ∞ when it never gets that small (the
    ``printed`` form with ρ1 ≥ 2 grows with d)."""
    logit = math.log(1.0 / eps - 1.0)  # ν = 1 / (1 + e^x) < eps  ⇔  x > logit
    if p.form == "notes":  # x = α (2 (d − ρ2)/(ρ1 − ρ2) − 1)
        return p.rho2 + 0.5 * (p.rho1 - p.rho2) * (1.0 + logit / p.alpha)
    scale = (2.0 / p.rho1 - 1.0) * p.alpha  # x = (d − ρ2) / scale
    return p.rho2 + logit * scale if scale > 0.0 else math.inf


@dataclass(frozen=True, slots=True)
class Gains:
    """γ1 (kept partition s1) and γ2 (released partition s2) of eq. (25); case studies: 3."""

    gamma1: float = 3.0
    gamma2: float = 3.0

    def __post_init__(self) -> None:
        for key in ("gamma1", "gamma2"):
            if not getattr(self, key) > 0.0:
                raise ConfigError(f"gains.{key} must be positive, got {getattr(self, key)}")


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Everything that selects and tunes a controller.

    ``nu2`` (task relaxation) is not given in the paper. Its default starts relaxing a little earlier
    than the repulsion (ρ1 = 0.35 m, ρ2 = 0.10 m, vs 0.30/0.05 for ν1), so the kept task has already
    freed the redundancy when the repulsion becomes strong, and ν2 ≈ 1 before the safety distance
    ρ2 of ν1 can be reached.
    """

    kind: Literal["paper", "ibvs", "abandon", "additive"] = "paper"
    gains: Gains = field(default_factory=Gains)
    nu1: ProximityParams = field(default_factory=ProximityParams)
    nu2: ProximityParams = field(default_factory=lambda: ProximityParams(rho1=0.35, rho2=0.10, alpha=7.0))
    repulsion: RepulsionParams = field(default_factory=RepulsionParams)
    abandon_threshold: float = 0.5  # `abandon`: visual task dropped while ν2 exceeds this
    posture_gain: float = 0.0  # 1/s; 0 = off (the paper's law). Lowest-priority posture term.
    anticipation_s: float = 0.0  # s; 0 = off (the paper's law). ν sees the distance this far ahead.
    joint_limit_gain: float = 0.0  # rad/s at a limit; 0 = off (the paper's law). Joint-limit avoidance.
    joint_limit_band: float = 0.35  # rad; the avoidance acts within this distance of a limit
    fov_guard_px: float = 0.0  # px; 0 = off (the paper's law). Below this FOV margin ν2 is scaled down.
    pinv: DampedPinv = field(default_factory=DampedPinv)

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise ConfigError(f"controller.kind: unknown controller {self.kind!r} "
                              f"(valid: {', '.join(CONTROLLER_KINDS)})")
        if not 0.0 < self.abandon_threshold < 1.0:
            raise ConfigError(f"controller.abandon_threshold must be in (0, 1), got {self.abandon_threshold}")
        if self.posture_gain < 0.0:
            raise ConfigError(f"controller.posture_gain must be >= 0, got {self.posture_gain}")
        if self.joint_limit_gain < 0.0 or not self.joint_limit_band > 0.0:
            raise ConfigError(f"controller.joint_limit_gain must be >= 0 and joint_limit_band > 0, got "
                              f"{self.joint_limit_gain}, {self.joint_limit_band}")
        if self.fov_guard_px < 0.0:
            raise ConfigError(f"controller.fov_guard_px must be >= 0, got {self.fov_guard_px}")
        if self.anticipation_s < 0.0:
            raise ConfigError(f"controller.anticipation_s must be >= 0, got {self.anticipation_s}")
        if self.repulsion.v_max < 0.0:
            raise ConfigError(f"controller.v_max must be >= 0, got {self.repulsion.v_max}")


@dataclass(slots=True)
class TaskInput:
    """One control step's inputs (arrays are not modified)."""

    s: np.ndarray  # (n,) current features
    s_des: np.ndarray  # (n,)
    s_des_dot: np.ndarray  # (n,) feed-forward of eq. (25)
    s1: np.ndarray  # (k,) kept features
    s1_des: np.ndarray  # (k,)
    s1_des_dot: np.ndarray  # (k,)
    L_hat: np.ndarray  # (n, 6) eq. (29)
    L1_hat: np.ndarray  # (k, 6)
    J: np.ndarray  # (6, nq) camera twist Jacobian in the camera frame
    q: np.ndarray  # (nq,)
    distances: np.ndarray  # (M,) surface distances to the obstacles (m)
    D: np.ndarray  # (M, 3) unit vectors obstacle → closest robot point
    J_P: np.ndarray  # (M, 3, nq) Jacobians of the closest points (eq. 22); read only where ``repels``
    obstacle_velocity: np.ndarray  # (M, 3)
    fov_margin_px: float = math.inf  # smallest distance of a target point to the image border


@dataclass(slots=True)
class ControlOutput:
    qd: np.ndarray  # (nq,) command before the robot's limits
    nu1: float  # largest repulsion activation over the obstacles
    nu2: float  # task relaxation (governed by the closest obstacle)
    visual_task_active: bool  # False while `abandon` has dropped the task


def null_space_projector(A: np.ndarray, pinv: DampedPinv) -> np.ndarray:
    """N = I − A⁺A (eq. 26). Only for tests and analysis: the law applies it without forming N."""
    return np.eye(A.shape[1]) - pinv.solve(A, A)


class SafeServoController:
    """Eq. (24) (``paper``) and the baselines ``ibvs`` (eq. 27), ``abandon`` and ``additive``.

    ``partitioned``: the kept features are the first rows of the full vector (sets ``s``, ``s_prime``),
    so the full-task command uses γ1 on them and γ2 on the released rows, as eq. (25); otherwise
    (``points``) the full task uses γ2 and the kept centroid/variance task γ1.
    """

    def __init__(self, params: ControllerParams, n_features: int, n_kept: int, partitioned: bool,
                 q_posture: np.ndarray | None = None,
                 q_limits: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.params = params
        g = params.gains
        self._gamma_full = np.full(n_features, g.gamma2)
        if partitioned:
            self._gamma_full[:n_kept] = g.gamma1
        self._gamma1 = g.gamma1
        self._q_posture = None if q_posture is None else np.asarray(q_posture, dtype=float).copy()
        self._q_limits = None if q_limits is None else (np.asarray(q_limits[0], float), np.asarray(q_limits[1], float))
        self._abandoned = False
        # a lowest-priority term is configured (the paper's law has none: no null-space solve to consider)
        self._secondary = params.joint_limit_gain > 0.0 or (params.posture_gain > 0.0 and self._q_posture is not None)
        # Beyond this effective distance ν1 < NEGLIGIBLE_NU: the obstacle's repulsion (and its J_P) is skipped.
        self._repulsion_reach = -math.inf if params.kind == "ibvs" else negligible_beyond(params.nu1)

    def reset(self) -> None:
        self._abandoned = False

    def effective_distances(self, distances: np.ndarray, D: np.ndarray, obstacle_velocity: np.ndarray) -> np.ndarray:
        """The distances that ν sees: shortened by how far each obstacle closes in over ``anticipation_s``.

        The paper notes (section III.C) that the obstacle's direction and speed are worth using; with
        ``anticipation_s`` = 0 (the published law) these are the measured distances.
        """
        tau = self.params.anticipation_s
        if tau <= 0.0 or distances.size == 0:
            return distances
        closing = np.maximum(np.einsum("ij,ij->i", D, obstacle_velocity), 0.0)  # D points obstacle → robot
        return distances - tau * closing

    def repels(self, effective_distances: np.ndarray) -> np.ndarray:
        """(M,) booleans: the obstacles whose repulsion (eqs. 21–22) the law computes, i.e. whose J_P it
        reads; the others are beyond reach (ν1 < NEGLIGIBLE_NU at these effective distances), or the
        controller (``ibvs``) has no repulsion."""
        return effective_distances < self._repulsion_reach

    def relaxation(self, effective_distances: np.ndarray) -> float:
        """ν2 (eq. 20 with ν2's parameters) of :meth:`effective_distances`, governed by the closest
        obstacle; 0 without obstacles."""
        if effective_distances.size == 0:
            return 0.0
        return nu(float(effective_distances.min()), self.params.nu2)

    def joint_limit_velocity(self, q: np.ndarray) -> np.ndarray:
        """Joint-limit avoidance: a push away from each limit closer than ``joint_limit_band``, growing
        linearly to ``joint_limit_gain`` (rad/s) at the limit; zero elsewhere and when off."""
        p = self.params
        out = np.zeros(q.shape[0])
        if p.joint_limit_gain <= 0.0 or self._q_limits is None:
            return out
        lo, hi = self._q_limits
        band = p.joint_limit_band
        out += np.clip((band - (q - lo)) / band, 0.0, 1.0)
        out -= np.clip((band - (hi - q)) / band, 0.0, 1.0)
        out *= p.joint_limit_gain
        return out

    def _proximity(self, x: TaskInput) -> tuple[float, float, np.ndarray]:
        """ν1 (max), ν2 (closest obstacle) and Σ_i J_Pᵢᵀ V_rep,i (eqs. 20–22)."""
        p = self.params
        q_rep = np.zeros(x.q.shape[0])
        if x.distances.size == 0:
            return 0.0, 0.0, q_rep
        d = self.effective_distances(x.distances, x.D, x.obstacle_velocity)
        nu1_max = 0.0
        for i, repels in enumerate(self.repels(d).tolist()):
            n1 = nu(float(d[i]), p.nu1)
            nu1_max = max(nu1_max, n1)
            if repels:
                q_rep += joint_repulsion(x.J_P[i], repulsive_velocity(n1, x.D[i], p.repulsion,
                                                                      x.obstacle_velocity[i]))
        return nu1_max, self.relaxation(d), q_rep

    def compute(self, x: TaskInput) -> ControlOutput:
        p = self.params
        pinv = p.pinv
        nu1, nu2, q_rep = self._proximity(x)
        if p.fov_guard_px > 0.0:
            # The kept centroid/area task does not bound the corners when rotation and tilt are released
            # (a rotated rectangle keeps μ20 + μ02): near the image border the released features return,
            # in proportion to the lost margin, before the target can leave the view.
            nu2 *= min(max(x.fov_margin_px / p.fov_guard_px, 0.0), 1.0)
        q_jl = self.joint_limit_velocity(x.q)
        s_com = x.s_des_dot + self._gamma_full * (x.s_des - x.s)  # eq. (25), both partitions
        kind = p.kind

        def full_task(b: np.ndarray) -> np.ndarray:
            return pinv.solve_task(x.L_hat, x.J, b)

        if kind == "ibvs":
            qd = full_task(s_com)  # eq. (27)
            active = True
        elif kind == "additive":
            qd = full_task(s_com) + q_rep
            active = True
        elif kind == "abandon":
            # Hysteresis (drop above the threshold, re-acquire below half of it) avoids chattering.
            if self._abandoned:
                self._abandoned = nu2 > 0.5 * p.abandon_threshold
            else:
                self._abandoned = nu2 > p.abandon_threshold
            qd = q_rep.copy() if self._abandoned else full_task(s_com)
            active = not self._abandoned
        else:  # paper, eq. (24) in blended form
            qd = (1.0 - nu2) * full_task(s_com)
            if nu2 >= NEGLIGIBLE_NU:  # below, the kept-task term (weight ν2) is rounding level: skipped
                A1 = x.L1_hat @ x.J
                s1_com = x.s1_des_dot + self._gamma1 * (x.s1_des - x.s1)  # eq. (25), kept partition
                # One solve for both (L̂1J)⁺ ṡ_com-1 and (L̂1J)⁺ (L̂1J) q̇_rep, i.e. N q̇_rep of eq. (26).
                # During interaction the joint-limit avoidance shares the kept task's null space with q̇_rep.
                q_free = q_rep + q_jl
                rhs = np.empty((A1.shape[0], 2))
                rhs[:, 0] = s1_com
                rhs[:, 1] = A1 @ q_free
                sol = pinv.solve(A1, rhs)
                q_kept = sol[:, 0]
                q_null = q_free - sol[:, 1]
                qd += nu2 * (q_kept + q_null)
            active = True

        # Lowest priority, in the null space of the full visual task: the posture pull and the joint-limit
        # avoidance; for eq. (24) faded out with ν2 (where the kept task's null space takes over above).
        if not active:
            qd = qd + q_jl  # `abandon` without a visual task: nothing to protect but the limits
        elif self._secondary:
            q_sec = q_jl.copy()
            if p.posture_gain > 0.0 and self._q_posture is not None:
                q_sec += p.posture_gain * (self._q_posture - x.q)
            if q_sec.any():
                q_sec -= full_task(x.L_hat @ (x.J @ q_sec))
                qd = qd + ((1.0 - nu2) if kind == "paper" else 1.0) * q_sec
        return ControlOutput(qd=qd, nu1=nu1, nu2=nu2, visual_task_active=active)
