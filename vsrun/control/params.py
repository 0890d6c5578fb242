"""What selects and tunes a controller: gains of eq. (25), ν1/ν2 of eq. (20), repulsion (eq. 21), the
extensions of eq. (24), barrier and QP settings. Validated on construction (one-line ConfigError).

These classes are the one source of the ``controller`` and ``gains`` config keys: vsrun.app.config
generates the Hydra schema (names, types, defaults) from their fields and builds them back from the
composed config. A nested parameter class is a config node of its own, unless its field's metadata says
``config_prefix`` (its fields then sit in the parent node, prefixed); ``config: False`` keeps a field out
of the config (its default, or a value the app gives from another node).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from vsrun.control.barriers import BarrierParams
from vsrun.control.pinv import DampedPinv
from vsrun.errors import ConfigError
from vsrun.safety.proximity import ProximityParams
from vsrun.safety.repulsion import RepulsionParams

__all__ = ["NEGLIGIBLE_NU", "Gains", "QpWeights", "ControllerParams", "negligible_beyond"]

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
class QpWeights:
    """Objective weights of ``qp`` (relative to the full feature task's weight 1 − ν2, as in eq. 24)."""

    kept: float = 10.0  # the kept task s1: high weight, it is never released
    posture: float = 1e-3  # lowest: pulls q̇ towards posture_gain (q* − q)
    damping: float = 1e-4  # on ‖q̇‖²: keeps the Hessian positive definite at singular tasks
    fov: float = 1e4  # on the FOV slack (px²): soft, but far above the visual task

    def __post_init__(self) -> None:
        for key in ("kept", "posture", "damping", "fov"):
            if not getattr(self, key) > 0.0:
                raise ConfigError(f"controller.qp.{key} must be positive, got {getattr(self, key)}")


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Everything that selects and tunes a controller.

    ``nu2`` (task relaxation) is not given in the paper. Its default starts relaxing a little earlier
    than the repulsion (ρ1 = 0.35 m, ρ2 = 0.10 m, vs 0.30/0.05 for ν1), so the kept task has already
    freed the redundancy when the repulsion becomes strong, and ν2 ≈ 1 before the safety distance
    ρ2 of ν1 can be reached.
    """

    kind: str = "paper"
    gains: Gains = field(default_factory=Gains, metadata={"config": False})  # the ``gains`` group
    nu1: ProximityParams = field(default_factory=ProximityParams)
    nu2: ProximityParams = field(default_factory=lambda: ProximityParams(rho1=0.35, rho2=0.10, alpha=7.0))
    repulsion: RepulsionParams = field(default_factory=RepulsionParams, metadata={"config_prefix": ""})
    abandon_threshold: float = 0.5  # `abandon`: visual task dropped while ν2 exceeds this
    posture_gain: float = 0.0  # 1/s; 0 = off (the paper's law). Lowest-priority posture term.
    anticipation_s: float = 0.0  # s; 0 = off (the paper's law). ν sees the distance this far ahead.
    joint_limit_gain: float = 0.0  # rad/s at a limit; 0 = off (the paper's law). Joint-limit avoidance.
    joint_limit_band: float = 0.35  # rad; the avoidance acts within this distance of a limit
    fov_guard_px: float = 0.0  # px; 0 = off (the paper's law). Below this FOV margin ν2 is scaled down.
    pinv: DampedPinv = field(default_factory=DampedPinv, metadata={"config_prefix": "pinv_"})
    barriers: BarrierParams = field(default_factory=BarrierParams)  # `qp`, `evade`, `extended`
    qp: QpWeights = field(default_factory=QpWeights)

    def __post_init__(self) -> None:  # ``kind`` is checked by the registry (controllers.controller_class)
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
