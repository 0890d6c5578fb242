"""Typed structured configs (registered in Hydra's ConfigStore) and their conversion to run parameters.

Hydra checks types and unknown keys against these dataclasses when composing; :func:`validate`
adds the checks types cannot express (ρ2 < ρ1, positive gains, known names) and raises
:class:`vsrun.errors.ConfigError` naming the key, before an episode starts.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from hydra.core.config_store import ConfigStore

from vsrun.control.controllers import controller_names
from vsrun.control.barriers import BarrierParams
from vsrun.control.params import ControllerParams, Gains, QpWeights
from vsrun.control.pinv import DampedPinv
from vsrun.episode.metrics import MetricSettings
from vsrun.episode.spec import CAMERA_SOURCES, EpisodeSpec, EstimatorSpec, SensorSpec, resolve_model_path
from vsrun.errors import ConfigError
from vsrun.outputs.snapshots import SnapshotSettings, SnapshotView
from vsrun.planning.base import Planner
from vsrun.planning.hold import HoldPlanner
from vsrun.robot.model import DEFAULT_MJCF
from vsrun.safety.proximity import ProximityParams
from vsrun.safety.repulsion import RepulsionParams
from vsrun.sim.obstacles import obstacles_from_config
from vsrun.sim.scene import ROBOTS, CameraMount, SceneSpec, TargetSpec

__all__ = [
    "ProximityConfig", "ControllerConfig", "GainsConfig", "FeaturesConfig", "EstimatorConfig",
    "ObstacleConfig", "ScenarioConfig", "RobotConfig", "CameraConfig", "TargetConfig", "SnapshotsConfig",
    "RecordConfig",
    "SimConfig", "TaskConfig", "MetricsConfig", "VsrunConfig", "register_configs", "controller_params", "validate",
    "scene_spec", "planner", "episode_spec", "snapshot_settings", "compose_spec",
    "PLANNERS", "RECORD_MODES", "CAMERA_SOURCES",
]

PLANNERS = ("auto", "hold", "fuzzy", "gradient")
RECORD_MODES = ("off", "save", "spawn", "connect")


@dataclass
class ProximityConfig:
    rho1: float = 0.3
    rho2: float = 0.05
    alpha: float = 7.0
    form: str = "notes"


@dataclass
class BarriersConfig:
    """vsrun.control.barriers.BarrierParams (qp, evade, safe)."""

    detect_m: float = 0.3
    margin_m: float = 0.01
    gamma: float = 10.0
    env_detect_m: float = 0.15
    env_margin_m: float = 0.005
    env_gamma: float = 10.0
    fov_detect_px: float = 120.0
    fov_margin_px: float = 10.0
    fov_gamma: float = 5.0
    joint_margin_rad: float = 0.02
    joint_gamma: float = 10.0


@dataclass
class QpConfig:
    """vsrun.control.params.QpWeights (qp)."""

    kept: float = 10.0
    posture: float = 1e-3
    damping: float = 1e-4
    fov: float = 1e4


@dataclass
class ControllerConfig:
    kind: str = "paper"
    nu1: ProximityConfig = field(default_factory=ProximityConfig)
    nu2: ProximityConfig = field(default_factory=lambda: ProximityConfig(rho1=0.35, rho2=0.10))
    v_max: float = 5.0
    pivot: bool = False
    abandon_threshold: float = 0.5
    posture_gain: float = 0.0
    anticipation_s: float = 0.0
    joint_limit_gain: float = 0.0
    joint_limit_band: float = 0.35
    fov_guard_px: float = 0.0
    pinv_eps: float = 0.005
    pinv_lambda_max: float = 0.05
    barriers: BarriersConfig = field(default_factory=BarriersConfig)
    qp: QpConfig = field(default_factory=QpConfig)


@dataclass
class GainsConfig:
    gamma1: float = 3.0
    gamma2: float = 3.0


@dataclass
class FeaturesConfig:
    name: str = "s_prime"


@dataclass
class EstimatorConfig:
    mode: str = "mean"
    depth: str = "true"


@dataclass
class ObstacleConfig:
    radius: float = 0.06
    # Rows [t, x, y, z]; typed loosely because OmegaConf rejects ints (``[0, 0.6, ...]``) in nested float
    # lists. vsrun.sim.obstacles validates every row and names the bad one.
    waypoints: list[Any] = field(default_factory=list)


@dataclass
class ScenarioConfig:
    name: str = "free"
    duration_s: float = 10.0
    obstacles: list[ObstacleConfig] = field(default_factory=list)


@dataclass
class RobotConfig:
    name: str = "lwr4"
    model: str = "lwr4.xml"
    q_des: list[float] = field(default_factory=list)
    q_init: list[float] = field(default_factory=list)


@dataclass
class CameraConfig:
    fovy_deg: float = 60.0
    width: int = 640
    height: int = 480
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    source: str = "model"  # "model": analytic projection of the corners; "image": rendered frames
    pixel_noise_std: float = 0.0  # px, Gaussian noise on the measured corners (seeded)


@dataclass
class TargetConfig:
    width: float = 0.16
    height: float = 0.10
    center: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.3])
    yaw_deg: float = 0.0
    depth_des: float = 0.2422
    corners: list[Any] = field(default_factory=list)  # [[x, y], ...] target frame; empty: the rectangle


@dataclass
class SnapshotsConfig:
    """figures/snapshots.png (:class:`vsrun.outputs.snapshots.SnapshotSettings`, same defaults)."""

    times_s: list[float] = field(default_factory=list)  # empty: the interaction's instants, or evenly spread
    count: int = 4  # instants spread evenly when there is no obstacle
    lookat: list[float] = field(default_factory=lambda: [0.33, 0.0, 0.46])  # the fixed third-person camera
    distance: float = 1.5
    azimuth: float = 35.0
    elevation: float = -30.0
    width: int = 360
    height: int = 324


@dataclass
class RecordConfig:
    mode: str = "save"
    decimate: int = 10  # 3-D entities every `decimate` control steps; scalars at full rate
    url: str = "rerun+http://127.0.0.1:9876/proxy"
    figures: bool = True
    snapshots: SnapshotsConfig = field(default_factory=SnapshotsConfig)


@dataclass
class SimConfig:
    physics_dt: float = 0.001
    control_rate_hz: float = 100.0


@dataclass
class TaskConfig:
    ramp_s: float = 0.0  # s; > 0: the desired features move from the initial ones to the goal (smoothstep)


@dataclass
class MetricsConfig:
    convergence_tol: float = 1e-3
    relaxed_nu2: float = 0.5


@dataclass
class VsrunConfig:
    experiment_name: str = "run"
    seed: int = 0
    planner: str = "auto"  # auto: the fuzzy planner when fuzzy.enabled, else hold
    features: FeaturesConfig = field(default_factory=FeaturesConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    gains: GainsConfig = field(default_factory=GainsConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    robot: RobotConfig = field(default_factory=RobotConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
    record: RecordConfig = field(default_factory=RecordConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    metrics: MetricsConfig = field(default_factory=MetricsConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    fuzzy: dict[str, Any] = field(default_factory=dict)  # validated by the planner's own loader


def register_configs() -> None:
    ConfigStore.instance().store(name="vsrun_schema", node=VsrunConfig)


def _proximity(cfg: Any, key: str) -> ProximityParams:
    try:
        return ProximityParams(rho1=float(cfg.rho1), rho2=float(cfg.rho2), alpha=float(cfg.alpha), form=cfg.form)
    except ConfigError as e:
        raise ConfigError(f"{key}: {str(e).removeprefix('proximity: ').removeprefix('proximity.')}") from None


def controller_params(cfg: Any) -> ControllerParams:
    """ControllerParams from the composed config (``controller`` and ``gains`` nodes)."""
    c = cfg.controller
    if c.kind not in controller_names():
        raise ConfigError(f"controller.kind: unknown controller {c.kind!r} (valid: {', '.join(controller_names())})")
    gains = Gains(gamma1=float(cfg.gains.gamma1), gamma2=float(cfg.gains.gamma2))
    return ControllerParams(
        kind=c.kind, gains=gains, nu1=_proximity(c.nu1, "controller.nu1"), nu2=_proximity(c.nu2, "controller.nu2"),
        repulsion=RepulsionParams(v_max=float(c.v_max), pivot=bool(c.pivot)),
        abandon_threshold=float(c.abandon_threshold), posture_gain=float(c.posture_gain),
        anticipation_s=float(c.anticipation_s), joint_limit_gain=float(c.joint_limit_gain),
        joint_limit_band=float(c.joint_limit_band), fov_guard_px=float(c.fov_guard_px),
        pinv=DampedPinv(eps=float(c.pinv_eps), lambda_max=float(c.pinv_lambda_max)),
        barriers=BarrierParams(**{f.name: float(c.barriers[f.name]) for f in fields(BarrierParams)}),
        qp=QpWeights(**{f.name: float(c.qp[f.name]) for f in fields(QpWeights)}),
    )


def scene_spec(cfg: Any) -> SceneSpec:
    """The MuJoCo scene of the composed config (target, camera mount, obstacles, physics step, robot)."""
    t, c = cfg.target, cfg.camera
    return SceneSpec(
        target=TargetSpec(width=float(t.width), height=float(t.height), center=np.array(t.center, dtype=float),
                          yaw_deg=float(t.yaw_deg), corners=list(t.corners) or None),
        camera=CameraMount(offset=np.array(c.offset, dtype=float), fovy_deg=float(c.fovy_deg),
                           width=int(c.width), height=int(c.height)),
        obstacles=obstacles_from_config(list(cfg.scenario.obstacles)),
        physics_dt=float(cfg.sim.physics_dt),
        robot=cfg.robot.name,
    )


def planner(cfg: Any, params: ControllerParams) -> Planner:
    """The planner of the desired kept features (``planner``; ``auto``: fuzzy when a rule set is on)."""
    choice = cfg.planner
    fuzzy_on = bool(cfg.fuzzy.get("enabled", False))
    if choice == "auto":
        choice = "fuzzy" if fuzzy_on else "hold"
    if choice == "hold":
        return HoldPlanner()
    if choice == "gradient":
        from vsrun.planning.gradient import GradientPlanner

        return GradientPlanner(gamma=params.gains.gamma1)
    if not fuzzy_on:
        raise ConfigError("planner=fuzzy needs a fuzzy rule set: add fuzzy=on (or another rule set)")
    from vsrun.planning.fuzzy import fuzzy_planner_from_config

    return fuzzy_planner_from_config(cfg.fuzzy)


def episode_spec(cfg: Any) -> EpisodeSpec:
    """The one conversion of a composed config to the typed episode the core runs."""
    if cfg.robot.name not in ROBOTS:
        raise ConfigError(f"robot.name: unknown robot {cfg.robot.name!r} (valid: {', '.join(ROBOTS)})")
    params = controller_params(cfg)
    c = cfg.camera
    return EpisodeSpec(
        scene=scene_spec(cfg),
        q_des=np.array(list(cfg.robot.q_des), dtype=float),
        q_init=np.array(list(cfg.robot.q_init), dtype=float),
        features=cfg.features.name,
        controller=params,
        estimator=EstimatorSpec(mode=cfg.estimator.mode, depth=cfg.estimator.depth,
                                z_des=float(cfg.target.depth_des)),
        planner=planner(cfg, params),
        sensor=SensorSpec(source=c.source, pixel_noise_std=float(c.pixel_noise_std),
                          frame_stride=int(cfg.record.decimate) if cfg.record.mode != "off" else 0),
        model=resolve_model_path(cfg.robot.model) if cfg.robot.name == "lwr4" else DEFAULT_MJCF,
        duration_s=float(cfg.scenario.duration_s),
        control_rate_hz=float(cfg.sim.control_rate_hz),
        ramp_s=float(cfg.task.ramp_s),
        seed=int(cfg.seed),
        metrics=MetricSettings(convergence_tol=float(cfg.metrics.convergence_tol),
                               relaxed_nu2=float(cfg.metrics.relaxed_nu2)),
    )


def snapshot_settings(cfg: Any) -> SnapshotSettings:
    """The snapshot figure's instants and view (``record.snapshots``)."""
    c = cfg.record.snapshots
    view = SnapshotView(lookat=tuple(float(x) for x in c.lookat), distance=float(c.distance),
                        azimuth=float(c.azimuth), elevation=float(c.elevation), width=int(c.width),
                        height=int(c.height))
    return SnapshotSettings(times_s=tuple(float(t) for t in c.times_s), count=int(c.count), view=view)


def compose_spec(preset: str | None = None, overrides: list[str] | tuple[str, ...] = ()) -> EpisodeSpec:
    """Compose ``conf/`` like the CLI (``preset``: case1, case2 or None), validate, convert to a spec."""
    from vsrun.app.inspect import compose_config

    return episode_spec(compose_config(preset, list(overrides)))


def _check(cond: bool, key: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{key}: {msg}")


def validate(cfg: Any) -> None:
    """Every check that the schema's types cannot express; raises ConfigError naming the key."""
    from vsrun.vision.features import FEATURE_SET_NAMES

    _check(cfg.features.name in FEATURE_SET_NAMES, "features.name",
           f"unknown feature set {cfg.features.name!r} (valid: {', '.join(FEATURE_SET_NAMES)})")
    _check(cfg.planner in PLANNERS, "planner", f"unknown planner {cfg.planner!r} (valid: {', '.join(PLANNERS)})")
    _check(cfg.record.mode in RECORD_MODES, "record.mode",
           f"unknown mode {cfg.record.mode!r} (valid: {', '.join(RECORD_MODES)})")
    _check(cfg.record.decimate >= 1, "record.decimate", f"must be >= 1, got {cfg.record.decimate}")
    _check(cfg.camera.source in CAMERA_SOURCES, "camera.source",
           f"unknown source {cfg.camera.source!r} (valid: {', '.join(CAMERA_SOURCES)})")
    _check(0.0 < cfg.camera.fovy_deg < 170.0, "camera.fovy_deg", f"must be in (0, 170), got {cfg.camera.fovy_deg}")
    _check(cfg.camera.width > 0 and cfg.camera.height > 0, "camera.width/height", "must be positive")
    _check(cfg.camera.pixel_noise_std >= 0.0, "camera.pixel_noise_std", "must be >= 0")
    _check(len(cfg.camera.offset) == 3, "camera.offset", "needs 3 numbers (m, flange frame)")
    _check(cfg.scenario.duration_s > 0.0, "scenario.duration_s", f"must be positive, got {cfg.scenario.duration_s}")
    _check(cfg.sim.physics_dt > 0.0, "sim.physics_dt", f"must be positive, got {cfg.sim.physics_dt}")
    _check(cfg.sim.control_rate_hz > 0.0, "sim.control_rate_hz", "must be positive")
    ratio = 1.0 / (cfg.sim.control_rate_hz * cfg.sim.physics_dt)
    _check(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, "sim.control_rate_hz",
           f"the control period must be a whole number of physics steps (got {ratio:g})")
    _check(cfg.target.depth_des > 0.0, "target.depth_des", "must be positive")
    _check(cfg.target.width > 0.0 and cfg.target.height > 0.0, "target.width/height", "must be positive")
    _check(cfg.task.ramp_s >= 0.0, "task.ramp_s", f"must be >= 0, got {cfg.task.ramp_s}")
    _check(cfg.metrics.convergence_tol > 0.0, "metrics.convergence_tol", "must be positive")
    obstacles_from_config(list(cfg.scenario.obstacles))  # every waypoint row, naming the bad one
    for key in ("q_des", "q_init"):
        _check(len(getattr(cfg.robot, key)) > 0, f"robot.{key}", "is empty")
    controller_params(cfg)
    snapshot_settings(cfg)
