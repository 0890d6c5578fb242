"""First-order barriers h(q, t) ≥ 0 of the control step, as linear rows on q̇, one module each.

A barrier keeps ḣ ≥ −γ h, i.e. −(∂h/∂q) q̇ ≤ γ h + ∂h/∂t; over one control period Δt it keeps
h_{k+1} ≥ (1 − γΔt) h_k, which needs γΔt ≤ 1 (checked by :meth:`BarrierParams.check_period`).

Every module of this package but ``base`` and ``joints`` defines one :class:`Barrier` subclass decorated
with :func:`register`; :func:`barrier_classes` discovers them, so a new barrier is one new file here. The
joint position and speed limits are bounds on q̇, not rows: :func:`joint_bounds`.
"""

from __future__ import annotations

import importlib
import pkgutil

from vsrun.control.barriers.base import Barrier, BarrierParams, BarrierRows, BarrierSet
from vsrun.control.barriers.joints import joint_bounds

__all__ = ["Barrier", "BarrierParams", "BarrierRows", "BarrierSet", "barrier_classes", "joint_bounds", "register"]

_REGISTRY: dict[str, type[Barrier]] = {}
_discovered = False


def register(cls: type[Barrier]) -> type[Barrier]:
    """Class decorator: make ``cls`` one of the barriers of the barrier controllers."""
    _REGISTRY[cls.name] = cls
    return cls


def barrier_classes() -> tuple[type[Barrier], ...]:
    """Every barrier, in the order their rows are stacked (:attr:`Barrier.order`)."""
    global _discovered
    if not _discovered:
        _discovered = True
        for module in pkgutil.iter_modules(__path__):
            if module.name not in ("base", "joints"):
                importlib.import_module(f"{__name__}.{module.name}")
    return tuple(sorted(_REGISTRY.values(), key=lambda cls: cls.order))
