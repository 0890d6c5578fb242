"""Desired-feature trajectories s_des(t) and their rates, the feed-forward ṡ_des of eqs. (4) and (25).

``duration = 0`` is the classic constant goal (a step at t = 0). Otherwise the reference moves from the
initial features to the goal along a smoothstep, s_des(t) = s0 + σ(t/T)(s* − s0) with σ(u) = 3u² − 2u³, so
the command starts at zero error and zero reference speed: the speed peak of a plain step response
(and the risk of losing the target in the first instants) goes away, while the exponential decrease
of eq. (4) holds around the moving reference.

After an interaction the kept desired values return to the nominal reference exponentially (gain γ1 of
eq. 25), one Euler step per control step: :func:`return_to_nominal`, compiled (vsrun.jit) because it runs
on every step without interaction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun import jit
from vsrun.errors import ConfigError

__all__ = ["FeatureReference", "return_to_nominal"]


@dataclass(slots=True)
class FeatureReference:
    start: np.ndarray  # s0
    goal: np.ndarray  # s*
    duration: float  # T, s; 0 = constant goal

    def __post_init__(self) -> None:
        if not self.duration >= 0.0:
            raise ConfigError(f"task.ramp_s must be >= 0, got {self.duration}")
        self.start = np.array(self.start, dtype=float)
        self.goal = np.array(self.goal, dtype=float)

    def settled(self, t: float) -> bool:
        """True once s_des(t) is the goal for good (``at`` writes the same values from then on)."""
        return self.duration == 0.0 or t >= self.duration

    def at(self, t: float, s: np.ndarray, s_dot: np.ndarray) -> None:
        """Write s_des(t) into ``s`` and ṡ_des(t) into ``s_dot``."""
        T = self.duration
        if T == 0.0 or t >= T:
            s[:] = self.goal
            s_dot[:] = 0.0
            return
        u = max(t, 0.0) / T
        sigma, sigma_dot = u * u * (3.0 - 2.0 * u), 6.0 * u * (1.0 - u) / T
        np.subtract(self.goal, self.start, out=s_dot)
        np.multiply(s_dot, sigma, out=s)
        s += self.start
        s_dot *= sigma_dot


def return_to_nominal_numpy(s1_des: np.ndarray, s1_des_dot: np.ndarray, s1_nom: np.ndarray, s1_nom_dot: np.ndarray,
                            gamma: float, dt: float) -> None:
    """:func:`return_to_nominal` in numpy (its reference)."""
    np.subtract(s1_des, s1_nom, out=s1_des_dot)
    s1_des_dot *= gamma
    np.subtract(s1_nom_dot, s1_des_dot, out=s1_des_dot)
    s1_des += s1_des_dot * dt


@jit.kernel("void(float64[::1], float64[::1], float64[::1], float64[::1], float64, float64)",
            reference=return_to_nominal_numpy)
def return_to_nominal(s1_des, s1_des_dot, s1_nom, s1_nom_dot, gamma, dt):
    """In place: ṡ1_des = ṡ1_nom − γ1 (s1_des − s1_nom), then s1_des += ṡ1_des dt (arrays of one length); in
    loops, one dispatch instead of five numpy calls."""
    for i in range(s1_des.shape[0]):
        rate = s1_nom_dot[i] - gamma * (s1_des[i] - s1_nom[i])
        s1_des_dot[i] = rate
        s1_des[i] += rate * dt
