"""The settings of obstacle sensing (the ``sensing`` config group), validated on construction."""

from __future__ import annotations

import math
from dataclasses import dataclass

from vsrun.errors import ConfigError

__all__ = ["SENSING_KINDS", "FILTER_MODELS", "SensingParams"]

SENSING_KINDS = ("oracle", "tracked", "depth")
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
    ``depth``: a depth camera fixed in the scene (at ``camera_position``, looking at ``camera_look_at`` with the
    world's z up; ``width`` × ``height`` pixels, vertical field of view ``fovy_deg``), ray-cast at ``rate_hz``
    and delivered ``latency_s`` later. Its depth noise has the standard deviation ``depth_noise_per_m`` z² (z in
    m), a pixel returns nothing outside [``min_range_m``, ``max_range_m``] or with probability ``invalid_share``.
    The pixels explained by the static scene and by the robot's capsules are removed; what is left counts as
    occupied from ``noise_sigmas`` standard deviations in front of its reading to behind the robot (the
    occluded space), and the distances to it are resolved up to ``roi_m`` from the robot. The point cluster's
    centroid is tracked by the same Kalman filter (``model``, ``process_noise``) with a measurement noise of
    ``cluster_std_m`` per axis, which gives the obstacle velocity (docs/safety.md).
    """

    kind: str = "oracle"
    rate_hz: float = 30.0
    latency_s: float = 0.05
    noise_std_m: float = 0.01
    dropout: float = 0.0
    model: str = "cv"
    process_noise: float = 5.0
    initial_speed_std_mps: float = 1.0
    camera_position: tuple[float, float, float] = (2.0, -1.2, 1.5)
    camera_look_at: tuple[float, float, float] = (0.3, 0.0, 0.6)
    width: int = 160
    height: int = 120
    fovy_deg: float = 43.0
    min_range_m: float = 0.5
    max_range_m: float = 4.5
    depth_noise_per_m: float = 1.5e-3
    invalid_share: float = 0.01
    noise_sigmas: float = 3.0
    roi_m: float = 0.4
    cluster_std_m: float = 0.01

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
        for key in ("dropout", "invalid_share"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and 0.0 <= value < 1.0):
                raise ConfigError(f"sensing.{key}: must be in [0, 1), got {value!r}")
        self._check_depth()

    def _check_depth(self) -> None:
        for key in ("camera_position", "camera_look_at"):
            value = getattr(self, key)
            if len(value) != 3 or not all(isinstance(v, int | float) and math.isfinite(v) for v in value):
                raise ConfigError(f"sensing.{key}: must be 3 finite numbers (m, world), got {list(value)!r}")
        if math.dist(self.camera_position, self.camera_look_at) < 1e-6:
            raise ConfigError("sensing.camera_look_at: must differ from sensing.camera_position")
        for key in ("width", "height"):
            value = getattr(self, key)
            if not (isinstance(value, int) and not isinstance(value, bool) and 2 <= value <= 4096):
                raise ConfigError(f"sensing.{key}: must be a whole number of pixels in [2, 4096], got {value!r}")
        if not (isinstance(self.fovy_deg, int | float) and 1.0 <= self.fovy_deg <= 170.0):
            raise ConfigError(f"sensing.fovy_deg: must be in [1, 170] degrees, got {self.fovy_deg!r}")
        for key in ("depth_noise_per_m", "noise_sigmas", "cluster_std_m", "min_range_m"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"sensing.{key}: must be a number >= 0, got {value!r}")
        for key in ("roi_m", "max_range_m"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"sensing.{key}: must be a positive number, got {value!r}")
        if self.max_range_m <= self.min_range_m:
            raise ConfigError(f"sensing.max_range_m: must exceed min_range_m ({self.min_range_m:g}), "
                              f"got {self.max_range_m!r}")

    @property
    def oracle(self) -> bool:
        return self.kind == "oracle"

    @property
    def depth(self) -> bool:
        return self.kind == "depth"
