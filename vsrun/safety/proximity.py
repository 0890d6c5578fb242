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

import numpy as np

from vsrun import jit
from vsrun.errors import ConfigError

__all__ = ["ProximityParams", "nu", "proximities", "proximities_numpy", "NU_FORMS"]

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
            raise ConfigError(f"need 0 < rho2 < rho1, got rho1={self.rho1}, rho2={self.rho2}")
        if not self.alpha > 0.0:
            raise ConfigError(f"alpha must be positive, got {self.alpha}")
        if self.form not in NU_FORMS:
            raise ConfigError(f"form: unknown form {self.form!r} (valid: {', '.join(NU_FORMS)})")


def nu(d: float, p: ProximityParams) -> float:
    """ν(d) of eq. (20), in (0, 1), decreasing in the distance ``d`` (m); ``d = inf`` gives 0."""
    return _nu_of(d, p.rho1, p.rho2, p.alpha, p.form == "printed")


def _nu_of(d, rho1, rho2, alpha, printed):
    """:func:`nu` on the parameters' numbers: the one formula of the Python path and the kernel."""
    if printed:
        x = (d - rho2) / ((2.0 / rho1 - 1.0) * alpha)
    else:
        x = alpha * (2.0 * (d - rho2) / (rho1 - rho2) - 1.0)
    # Numerically safe logistic: exp overflows for large positive x.
    if x >= 0.0:
        e = math.exp(-x) if x < 700.0 else 0.0
        return e / (1.0 + e)
    return 1.0 / (1.0 + math.exp(x))


_nu = jit.helper(_nu_of)  # compiled for the kernel; nu() keeps calling the Python function


def proximities(d: np.ndarray, p1: ProximityParams, p2: ProximityParams, reach: float, nu1: np.ndarray,
                within: np.ndarray) -> tuple[float, float]:
    """ν of eq. (20) for all obstacles at once: ``nu1[m]`` = ν(d[m]; p1), ``within[m]`` = d[m] < reach;
    returns ν(min d; p2) and max ν1 (both 0 without obstacles). ``d``, ``nu1`` (float64) and ``within``
    (bool) are arrays of the same length, as :class:`vsrun.control.state.Interaction` holds them."""
    return _proximities(d, p1.rho1, p1.rho2, p1.alpha, p1.form == "printed", p2.rho1, p2.rho2, p2.alpha,
                        p2.form == "printed", reach, nu1, within)


def proximities_numpy(d: np.ndarray, p1: ProximityParams, p2: ProximityParams, reach: float, nu1: np.ndarray,
                      within: np.ndarray) -> tuple[float, float]:
    """:func:`proximities` in Python (the VSRUN_JIT=0 path)."""
    return _proximities_numpy(d, p1.rho1, p1.rho2, p1.alpha, p1.form == "printed", p2.rho1, p2.rho2, p2.alpha,
                              p2.form == "printed", reach, nu1, within)


def _proximities_numpy(d, rho1_1, rho2_1, alpha_1, printed_1, rho1_2, rho2_2, alpha_2, printed_2, reach, nu1,
                       within):
    """The reference of :func:`_proximities`: :func:`proximities` on the parameters' numbers."""
    for m, x in enumerate(d.tolist()):
        nu1[m] = _nu_of(x, rho1_1, rho2_1, alpha_1, printed_1)
    np.less(d, reach, out=within)
    if not d.size:
        return 0.0, 0.0
    return _nu_of(float(d.min()), rho1_2, rho2_2, alpha_2, printed_2), float(nu1.max())


@jit.kernel("UniTuple(float64, 2)(float64[::1], float64, float64, float64, boolean, float64, float64, float64, "
            "boolean, float64, float64[::1], boolean[::1])", reference=_proximities_numpy)
def _proximities(d, rho1_1, rho2_1, alpha_1, printed_1, rho1_2, rho2_2, alpha_2, printed_2, reach, nu1, within):
    """:func:`proximities` in one loop (tests/test_proximity.py checks it equal to the reference)."""
    if d.shape[0] == 0:
        return 0.0, 0.0
    d_min, nu1_max = np.inf, 0.0
    for m in range(d.shape[0]):
        nu1[m] = _nu(d[m], rho1_1, rho2_1, alpha_1, printed_1)
        within[m] = d[m] < reach
        d_min = min(d_min, d[m])
        nu1_max = max(nu1_max, nu1[m])
    return _nu(d_min, rho1_2, rho2_2, alpha_2, printed_2), nu1_max
