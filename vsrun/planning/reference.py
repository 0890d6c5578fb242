"""Desired-feature trajectories s_des(t) and their rates, the feed-forward ṡ_des of eqs. (4) and (25).

``duration = 0`` is the classic constant goal (a step at t = 0). Otherwise the reference moves from the
initial features to the goal along a smoothstep, s_des(t) = s0 + σ(t/T)(s* − s0) with σ(u) = 3u² − 2u³, so
the command starts at zero error and zero reference speed: the speed peak of a plain step response
(and the risk of losing the target in the first instants) goes away, while the exponential decrease
of eq. (4) holds around the moving reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun.errors import ConfigError

__all__ = ["FeatureReference"]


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
