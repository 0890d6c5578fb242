"""Obstacle sensors: the truth as the controller may know it (see the package docstring)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from vsrun.sensing.kalman import KalmanTrack
from vsrun.sensing.params import SensingParams

__all__ = ["ObstacleEstimate", "OracleSensor", "TrackedSensor", "make_sensor"]


@dataclass(slots=True)
class ObstacleEstimate:
    """The tracked points (sphere centres or capsule ends) as known at the control instant.

    ``velocity`` None: the caller takes the finite difference of the positions (the oracle). ``position_std``
    is the standard deviation of each coordinate of each point (m, one for all: the filter's), ``age_s`` the
    time since the newest reading was taken."""

    points: np.ndarray  # (P, 3)
    velocity: np.ndarray | None  # (P, 3)
    position_std: float = 0.0
    speed_std: float = 0.0
    age_s: float = 0.0


class OracleSensor:
    """The exact pose at every control step: the estimate is the truth itself (no copy)."""

    def __init__(self) -> None:
        self._estimate = ObstacleEstimate(points=np.zeros((0, 3)), velocity=None)

    def reset(self, truth: np.ndarray) -> None:
        self._estimate.points = truth

    def due(self, t: float) -> bool:
        return True

    def measure(self, t: float, truth: np.ndarray) -> None:
        self._estimate.points = truth

    def estimate(self, t: float) -> ObstacleEstimate:
        return self._estimate


class TrackedSensor:
    """Readings at ``rate_hz`` with ``latency_s``, noise and dropouts, filtered (:class:`KalmanTrack`)."""

    def __init__(self, params: SensingParams, n_points: int, rng: np.random.Generator) -> None:
        self.params, self.rng = params, rng
        self.period = 1.0 / params.rate_hz
        self.kalman = KalmanTrack(n_points, params.model, params.process_noise, params.noise_std_m**2,
                                  params.initial_speed_std_mps**2)
        self.pending: deque[tuple[float, np.ndarray]] = deque()
        self.next_sample = 0.0
        self.estimate_ = ObstacleEstimate(points=np.zeros((n_points, 3)), velocity=np.zeros((n_points, 3)))

    def _reading(self, truth: np.ndarray) -> np.ndarray:
        noise = self.params.noise_std_m
        return truth + self.rng.normal(scale=noise, size=truth.shape) if noise > 0.0 else np.array(truth)

    def reset(self, truth: np.ndarray) -> None:
        """The cell as seen before the episode: one reading of the t = 0 scene starts the filter."""
        self.pending.clear()
        self.kalman.start(0.0, self._reading(truth))
        self.next_sample = self.period

    def due(self, t: float) -> bool:
        return t >= self.next_sample - 1e-9

    def measure(self, t: float, truth: np.ndarray) -> None:
        """Take the reading of the sample instant just passed (at the control step ``t``), to arrive at
        ``t + latency_s`` unless the frame is dropped."""
        while self.next_sample <= t + 1e-9:
            self.next_sample += self.period
        if self.params.dropout > 0.0 and self.rng.random() < self.params.dropout:
            return
        self.pending.append((t, self._reading(truth)))

    def estimate(self, t: float) -> ObstacleEstimate:
        """Fold in every reading arrived by ``t``, then predict to ``t``."""
        latency = self.params.latency_s
        while self.pending and self.pending[0][0] + latency <= t + 1e-9:
            taken, z = self.pending.popleft()
            self.kalman.update(taken, z)
        points, velocity, P = self.kalman.predict(t)
        e = self.estimate_
        e.points[:], e.velocity[:] = points, velocity
        e.position_std, e.speed_std = float(np.sqrt(P[0, 0])), float(np.sqrt(P[1, 1]))
        e.age_s = t - self.kalman.t
        return e


def make_sensor(params: SensingParams, n_points: int, seed: int) -> OracleSensor | TrackedSensor:
    """The sensor of ``params`` for ``n_points`` tracked points, its noise seeded by ``seed`` (its own stream)."""
    if params.oracle or n_points == 0:
        return OracleSensor()
    return TrackedSensor(params, n_points, np.random.default_rng([seed, 0x5E45]))
