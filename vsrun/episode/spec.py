"""What one episode is, as typed objects: the scene, the robot's start and goal, the feature set, the
estimator, the controller, the planner, timing and metric settings.

An :class:`EpisodeSpec` is all :class:`vsrun.episode.loop.Episode` reads; a Hydra config converts to one
in one place (:func:`vsrun.app.config.episode_spec`), and notebook or campaign code builds one directly.
Specs are frozen and picklable, so process pools can ship them to workers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from vsrun.control.params import ControllerParams
from vsrun.episode.metrics import MetricSettings
from vsrun.errors import ConfigError
from vsrun.planning.base import Planner
from vsrun.planning.hold import HoldPlanner
from vsrun.robot.model import DEFAULT_MJCF
from vsrun.sensing.params import SensingParams
from vsrun.sim.scene import SceneSpec
from vsrun.vision.camera_timing import CameraTiming

__all__ = ["CAMERA_SOURCES", "CAMERA_FEATURES", "EstimatorSpec", "SensorSpec", "EpisodeSpec", "resolve_model_path"]

CAMERA_SOURCES = ("model", "image")
CAMERA_FEATURES = ("region", "markers")  # what camera.source=image measures


def resolve_model_path(model: str | Path) -> Path:
    """A robot model given in config: a path, or a file name among the shipped assets."""
    p = Path(model)
    if p.is_file():
        return p
    shipped = DEFAULT_MJCF.parent / p.name
    if shipped.is_file():
        return shipped
    raise ConfigError(f"robot.model: no such model file {str(model)!r}")


@dataclass(frozen=True, slots=True)
class EstimatorSpec:
    """L̂ of eq. (29): ``mode`` desired | current | mean, ``depth`` true | desired | plane, Z* (m)."""

    mode: str = "mean"
    depth: str = "true"
    z_des: float = 0.2422


@dataclass(frozen=True, slots=True)
class SensorSpec:
    """Where the features come from: ``model`` (analytic projection of the corners) or ``image`` (rendered
    frames, :mod:`vsrun.episode.sensor`: the target ``region``'s pixel moments or its corner ``markers``, at the
    camera's ``timing``, through intrinsics off by ``focal_scale`` and ``principal_offset_px``, with the
    occlusion rule (on or off, its area tolerance, the longest occlusion bridged); seeded Gaussian pixel noise on
    the corners (the region's edge with ``camera.source=image``); rendered frames kept every ``frame_stride``
    steps (0: none kept)."""

    source: str = "model"
    pixel_noise_std: float = 0.0
    frame_stride: int = 0
    features: str = "region"
    timing: CameraTiming = field(default_factory=CameraTiming)
    focal_scale: float = 1.0
    principal_offset_px: tuple[float, float] = (0.0, 0.0)
    occlusion_check: bool = True
    occlusion_area_tol: float = 0.05
    occlusion_max_s: float = 2.0

    def __post_init__(self) -> None:
        if self.source not in CAMERA_SOURCES:
            raise ConfigError(f"camera.source: unknown source {self.source!r} (valid: {', '.join(CAMERA_SOURCES)})")
        if not self.pixel_noise_std >= 0.0:
            raise ConfigError(f"camera.pixel_noise_std: must be >= 0, got {self.pixel_noise_std}")
        if self.features not in CAMERA_FEATURES:
            raise ConfigError(f"camera.features: unknown {self.features!r} (valid: {', '.join(CAMERA_FEATURES)})")
        if not (math.isfinite(self.focal_scale) and self.focal_scale > 0.0):
            raise ConfigError(f"camera.focal_scale: must be positive, got {self.focal_scale}")
        if len(self.principal_offset_px) != 2 or not all(math.isfinite(v) for v in self.principal_offset_px):
            raise ConfigError(f"camera.principal_offset_px: needs 2 numbers (u, v px), got {self.principal_offset_px}")
        if not 0.0 < self.occlusion_area_tol < 1.0:
            raise ConfigError(f"camera.occlusion_area_tol: must be in (0, 1), got {self.occlusion_area_tol}")
        if not self.occlusion_max_s >= 0.0:
            raise ConfigError(f"camera.occlusion_max_s: must be >= 0, got {self.occlusion_max_s}")
        if self.source == "model" and (self.focal_scale != 1.0 or any(self.principal_offset_px)):
            raise ConfigError("camera.focal_scale, camera.principal_offset_px: an intrinsics error needs "
                              "camera.source=image (the model source projects exactly)")


@dataclass(frozen=True, slots=True)
class EpisodeSpec:
    """One episode. ``q_des`` is the goal configuration (its view defines s*), ``q_init`` the start; the
    robot and its model file are the scene's (``scene.robot``, ``scene.model``)."""

    scene: SceneSpec
    q_des: np.ndarray
    q_init: np.ndarray
    features: str = "s_prime"
    controller: ControllerParams = field(default_factory=ControllerParams)
    estimator: EstimatorSpec = field(default_factory=EstimatorSpec)
    planner: Planner = field(default_factory=HoldPlanner)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    sensing: SensingParams = field(default_factory=SensingParams)  # how the controller sees the obstacles
    duration_s: float = 10.0
    control_rate_hz: float = 100.0
    ramp_s: float = 0.0  # s; > 0: desired features follow a smoothstep from the initial ones (eq. 25)
    seed: int = 0
    metrics: MetricSettings = field(default_factory=MetricSettings)

    def __post_init__(self) -> None:
        if not self.duration_s > 0.0:
            raise ConfigError(f"scenario.duration_s: must be positive, got {self.duration_s}")
        if not self.control_rate_hz > 0.0:
            raise ConfigError(f"sim.control_rate_hz: must be positive, got {self.control_rate_hz}")
        ratio = 1.0 / (self.control_rate_hz * self.scene.physics_dt)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ConfigError(f"sim.control_rate_hz: the control period must be a whole number of physics "
                              f"steps (got {ratio:g})")

    def with_(self, **changes) -> EpisodeSpec:
        """A copy with some fields replaced (``spec.with_(controller=..., seed=3)``)."""
        return replace(self, **changes)
