"""The settings of obstacle sensing (the ``sensing`` config group), validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass

from vsrun.errors import ConfigError

__all__ = ["SENSING_KINDS", "FILTER_MODELS", "SensingParams"]

SENSING_KINDS = ("oracle", "tracked")
FILTER_MODELS = ("cv", "ca")  # constant velocity, constant acceleration


@dataclass(frozen=True, slots=True)
class SensingParams:
    """How the controller sees the obstacles.

    ``oracle``: the exact pose every control step, the velocity by finite difference (the paper's assumption).
    ``tracked``: the pose (sphere centres, capsule end points) sampled at ``rate_hz`` (at the first control step
    at or after each sample instant), delivered ``latency_s`` later with Gaussian noise of ``noise_std_m`` per
    axis; a frame is lost with probability ``dropout``. A Kalman filter (``model`` cv or ca, white-noise
    acceleration or jerk of spectral density ``process_noise``, m²/s³ or m²/s⁵) gives the position, velocity and
    covariance predicted to the control instant. It starts from a reading of the scene at t = 0, at rest, with
    a velocity standard deviation ``initial_speed_std_mps``.
    """

    kind: str = "oracle"
    rate_hz: float = 30.0
    latency_s: float = 0.05
    noise_std_m: float = 0.01
    dropout: float = 0.0
    model: str = "cv"
    process_noise: float = 5.0
    initial_speed_std_mps: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SENSING_KINDS:
            raise ConfigError(f"sensing.kind: unknown sensing {self.kind!r} (valid: {', '.join(SENSING_KINDS)})")
        if self.model not in FILTER_MODELS:
            raise ConfigError(f"sensing.model: unknown filter model {self.model!r} (valid: {', '.join(FILTER_MODELS)})")
        for key in ("rate_hz", "process_noise", "initial_speed_std_mps"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"sensing.{key}: must be a positive number, got {value!r}")
        for key in ("latency_s", "noise_std_m"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"sensing.{key}: must be a number >= 0, got {value!r}")
        if not (isinstance(self.dropout, int | float) and 0.0 <= self.dropout < 1.0):
            raise ConfigError(f"sensing.dropout: must be in [0, 1), got {self.dropout!r}")

    @property
    def oracle(self) -> bool:
        return self.kind == "oracle"
