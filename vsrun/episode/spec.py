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
from vsrun.sim.obstacles import HumanArmSpec, ObstacleSpec
from vsrun.sim.scene import CameraMount, SceneSpec, TargetSpec
from vsrun.vision import features as feature_sets
from vsrun.vision.camera_timing import CameraTiming
from vsrun.vision.estimator import DEPTH_SOURCES, ESTIMATOR_MODES

__all__ = ["CAMERA_SOURCES", "CAMERA_FEATURES", "MAX_CONTROL_STEPS", "MAX_PHYSICS_PER_CONTROL", "FeaturesParams",
           "EstimatorSpec", "SensorSpec", "CameraParams", "ScenarioParams", "RobotParams", "SimParams", "TaskParams",
           "check_duration", "EpisodeSpec", "resolve_model_path"]

CAMERA_SOURCES = ("model", "image")
CAMERA_FEATURES = ("region", "markers")  # what camera.source=image measures
MAX_CONTROL_STEPS = 10**7  # the timeseries is preallocated: 28 h at 100 Hz
MAX_PHYSICS_PER_CONTROL = 10**4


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
class FeaturesParams:
    """The feature set servoed on (the ``features`` group): a registered feature set
    (:data:`vsrun.vision.features.FEATURE_SET_NAMES`)."""

    name: str = "s_prime"

    def __post_init__(self) -> None:
        names = feature_sets.FEATURE_SET_NAMES  # read now: a feature set may register after this import
        if self.name not in names:
            raise ConfigError(f"features.name: unknown feature set {self.name!r} (valid: {', '.join(names)})")


@dataclass(frozen=True, slots=True)
class EstimatorSpec:
    """L̂ of eq. (29): ``mode`` desired | current | mean, ``depth`` true | desired | plane, Z* (m, the
    target's ``depth_des``)."""

    mode: str = "mean"
    depth: str = "true"
    z_des: float = field(default=TargetSpec.depth_des, metadata={"config": False})

    def __post_init__(self) -> None:
        for key, valid in (("mode", ESTIMATOR_MODES), ("depth", DEPTH_SOURCES)):
            value = getattr(self, key)
            if value not in valid:
                raise ConfigError(f"estimator.{key}: unknown {key} {value!r} (valid: {', '.join(valid)})")


@dataclass(frozen=True, slots=True)
class SensorSpec:
    """Where the features come from: ``model`` (analytic projection of the corners) or ``image`` (rendered
    frames, :mod:`vsrun.episode.sensor`: the target ``region``'s pixel moments or its corner ``markers``, at the
    camera's ``timing``, through intrinsics off by ``focal_scale`` and ``principal_offset_px``, with the
    occlusion rule (on or off, its area tolerance, the longest occlusion bridged); seeded Gaussian pixel noise on
    the corners (the region's edge with ``camera.source=image``); rendered frames kept every ``frame_stride``
    steps (0: none kept)."""

    source: str = "model"  # "model": analytic projection of the corners; "image": rendered frames
    pixel_noise_std: float = 0.0  # px, Gaussian noise on the measured corners (seeded)
    frame_stride: int = field(default=0, metadata={"config": False})  # from ``record``
    features: str = "region"
    timing: CameraTiming = field(default_factory=CameraTiming, metadata={"config_prefix": ""})
    focal_scale: float = 1.0  # assumed / true focal length (intrinsics error of the pipeline)
    principal_offset_px: tuple[float, float] = (0.0, 0.0)  # assumed - true (u, v)
    occlusion_check: bool = True  # reject occluded frames (shape and area); false: take every frame found
    occlusion_area_tol: float = 0.05  # a region this much smaller than predicted is occluded
    occlusion_max_s: float = 2.0  # s, occluded longer: the target is lost

    def __post_init__(self) -> None:
        if self.source not in CAMERA_SOURCES:
            raise ConfigError(f"camera.source: unknown source {self.source!r} (valid: {', '.join(CAMERA_SOURCES)})")
        if not self.pixel_noise_std >= 0.0:
            raise ConfigError("camera.pixel_noise_std: must be >= 0")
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
class CameraParams:
    """The ``camera`` group: the mount and intrinsics of the scene, and where the features come from."""

    mount: CameraMount = field(default_factory=CameraMount, metadata={"config_prefix": ""})
    sensor: SensorSpec = field(default_factory=SensorSpec, metadata={"config_prefix": ""})


@dataclass(frozen=True, slots=True)
class ScenarioParams:
    """The ``scenario`` group: what moves around the robot (spheres, then human arms), for how long (s)."""

    name: str = "free"
    duration_s: float = 10.0
    obstacles: tuple[ObstacleSpec, ...] = ()
    arms: tuple[HumanArmSpec, ...] = ()


@dataclass(frozen=True, slots=True)
class RobotParams:
    """The ``robot`` group (conf/robot/<name>.yaml): the arm's model file, its case-study configurations
    (rad), the IK seed posture they are solved from and the obstacles of its case studies (``cases.case1``:
    conf/scenario/case1.yaml reads them), placed for its geometry."""

    name: str = "lwr4"
    model: str = "lwr4.xml"
    q_des: tuple[float, ...] = ()
    q_init: tuple[float, ...] = ()
    ik_seed: tuple[float, ...] = ()
    cases: dict[str, tuple[ObstacleSpec, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("q_des", "q_init", "ik_seed"):
            value = getattr(self, key)
            if not value and key != "ik_seed":
                raise ConfigError(f"robot.{key}: is empty")
            if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
                raise ConfigError(f"robot.{key}: must be a list of numbers (rad), got {list(value)}")


@dataclass(frozen=True, slots=True)
class SimParams:
    """The ``sim`` group: the physics step (s) and the control rate (Hz), a whole number of steps apart."""

    physics_dt: float = 0.001
    control_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        if not self.physics_dt > 0.0:
            raise ConfigError(f"sim.physics_dt: must be positive, got {self.physics_dt}")
        if not self.control_rate_hz > 0.0:
            raise ConfigError(f"sim.control_rate_hz: must be positive, got {self.control_rate_hz}")
        ratio = 1.0 / (self.control_rate_hz * self.physics_dt)
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ConfigError(f"sim.control_rate_hz, sim.physics_dt: the control period must be a whole number of "
                              f"physics steps (got {ratio:g})")
        if ratio > MAX_PHYSICS_PER_CONTROL:
            raise ConfigError(f"sim.control_rate_hz, sim.physics_dt: {ratio:.3g} physics steps per control period "
                              f"(at most {MAX_PHYSICS_PER_CONTROL})")


@dataclass(frozen=True, slots=True)
class TaskParams:
    """The ``task`` node: ``ramp_s`` > 0 moves the desired features from the initial ones to the goal along a
    smoothstep (feed-forward, eq. 25)."""

    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.ramp_s >= 0.0:
            raise ConfigError(f"task.ramp_s: must be >= 0, got {self.ramp_s}")


def check_duration(duration_s: float, control_rate_hz: float) -> None:
    """An episode lasts a positive time of at most :data:`MAX_CONTROL_STEPS` control steps."""
    if not duration_s > 0.0:
        raise ConfigError(f"scenario.duration_s: must be positive, got {duration_s}")
    steps = duration_s * control_rate_hz
    if steps > MAX_CONTROL_STEPS:
        raise ConfigError(f"scenario.duration_s * sim.control_rate_hz: {steps:.3g} control steps is too long "
                          f"(at most {MAX_CONTROL_STEPS:.0e}: the timeseries is preallocated)")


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
        SimParams(physics_dt=self.scene.physics_dt, control_rate_hz=self.control_rate_hz)
        check_duration(self.duration_s, self.control_rate_hz)

    def with_(self, **changes) -> EpisodeSpec:
        """A copy with some fields replaced (``spec.with_(controller=..., seed=3)``)."""
        return replace(self, **changes)
