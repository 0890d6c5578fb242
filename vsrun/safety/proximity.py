"""The proximity measure ν of eq. (20).

The printed exponent ``(‖D‖ − ρ2)/(2/ρ1 − 1)α`` stays near 0.5 over [ρ2, ρ1] under any literal parse,
which contradicts the text ("one below ρ2, zero above ρ1"). The default ``"notes"`` form is the reading
that does what the text says (docs/derivations.md),

    ν(d) = 1 / (1 + exp(α (2 (d − ρ2)/(ρ1 − ρ2) − 1))),

so ν(ρ2) = 0.9991 and ν(ρ1) = 0.0009 for α = 7. ``"printed"`` keeps the literal formula (parsed as
exponent = (d − ρ2) / ((2/ρ1 − 1) α)) for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from vsrun.errors import ConfigError

__all__ = ["ProximityParams", "nu", "NU_FORMS"]

NU_FORMS = ("notes", "printed")


@dataclass(frozen=True, slots=True)
class ProximityParams:
    """Parameters of one proximity function: full effect below ``rho2``, none above ``rho1`` (m)."""

    rho1: float = 0.3
    rho2: float = 0.05
    alpha: float = 7.0
    form: Literal["notes", "printed"] = "notes"

    def __post_init__(self) -> None:
        if not (self.rho2 > 0.0 and self.rho1 > self.rho2):
            raise ConfigError(f"proximity: need 0 < rho2 < rho1, got rho1={self.rho1}, rho2={self.rho2}")
        if not self.alpha > 0.0:
            raise ConfigError(f"proximity.alpha must be positive, got {self.alpha}")
        if self.form not in NU_FORMS:
            raise ConfigError(f"proximity.form: unknown form {self.form!r} (valid: {', '.join(NU_FORMS)})")


def nu(d: float, p: ProximityParams) -> float:
    """ν(d) of eq. (20), in (0, 1), decreasing in the distance ``d`` (m); ``d = inf`` gives 0."""
    if p.form == "notes":
        x = p.alpha * (2.0 * (d - p.rho2) / (p.rho1 - p.rho2) - 1.0)
    else:
        x = (d - p.rho2) / ((2.0 / p.rho1 - 1.0) * p.alpha)
    # Numerically safe logistic: exp overflows for large positive x.
    if x >= 0.0:
        e = math.exp(-x) if x < 700.0 else 0.0
        return e / (1.0 + e)
    return 1.0 / (1.0 + math.exp(x))
