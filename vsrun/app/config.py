"""Typed structured configs (registered in Hydra's ConfigStore) and their conversion to run parameters.

Hydra checks types and unknown keys against these dataclasses when composing; :func:`validate`
adds the checks types cannot express (ρ2 < ρ1, positive gains, known names) and raises
:class:`vsrun.errors.ConfigError` naming the key, before an episode starts.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, fields, make_dataclass
from importlib.resources import files
from typing import Any, get_type_hints

import numpy as np
import yaml
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from vsrun.control.barriers import BarrierParams
from vsrun.control.controllers import controller_names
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
from vsrun.sensing.params import SensingParams
from vsrun.sim.obstacles import human_arms_from_config, obstacles_from_config
from vsrun.sim.scene import ROBOTS, CameraMount, SceneSpec, TargetSpec

__all__ = [
    "ProximityConfig", "ControllerConfig", "GainsConfig", "FeaturesConfig", "EstimatorConfig",
    "ObstacleConfig", "ScenarioConfig", "RobotConfig", "CameraConfig", "TargetConfig", "SnapshotsConfig",
    "RecordConfig", "SimConfig", "TaskConfig", "MetricsConfig", "VsrunConfig", "register_configs", "plain_config",
    "controller_params", "validate", "scene_spec", "planner", "joint_configurations", "episode_spec",
    "snapshot_settings", "compose_spec", "PLANNERS", "RECORD_MODES", "CAMERA_SOURCES",
]

PLANNERS = ("auto", "hold", "fuzzy", "gradient")
RECORD_MODES = ("off", "save", "spawn", "connect")


@dataclass
class ProximityConfig:
    rho1: float = 0.3
    rho2: float = 0.05
    alpha: float = 7.0
    form: str = "notes"


def _schema_of(params: type, name: str) -> type:
    """A mutable Hydra schema node with the fields, types and defaults of a frozen parameter class, so the
    defaults live in one place (the parameter class)."""
    hints = get_type_hints(params)
    schema = make_dataclass(name, [(f.name, hints[f.name], field(default=f.default)) for f in fields(params)])
    schema.__module__ = __name__  # pickled by reference (joblib and Ray launchers ship configs to workers)
    return schema


BarriersConfig = _schema_of(BarrierParams, "BarriersConfig")  # vsrun.control.barriers.BarrierParams
QpConfig = _schema_of(QpWeights, "QpConfig")  # vsrun.control.params.QpWeights
SensingConfig = _schema_of(SensingParams, "SensingConfig")  # vsrun.sensing.params.SensingParams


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
    arms: list[Any] = field(default_factory=list)  # human arms (vsrun.sim.obstacles.HumanArmSpec fields)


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
    # None: a single run draws its figures, the jobs of a sweep do not (the sweep draws one comparison
    # figure after its jobs instead, docs/sweeps.md); true / false: every job draws them / none does.
    figures: bool | None = None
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
    sensing: SensingConfig = field(default_factory=SensingConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    fuzzy: dict[str, Any] = field(default_factory=dict)  # validated by the planner's own loader


@functools.cache  # once per process: storing the schema builds it (about 0.1 s), every composition called it
def register_configs() -> None:
    """The schema in Hydra's config store, the cached reading of conf/ (:mod:`vsrun.app.config_cache`) and
    the ``hydra/launcher=vsrun`` plugin (:mod:`vsrun.app.launcher`)."""
    from vsrun.app import launcher
    from vsrun.app.config_cache import install

    ConfigStore.instance().store(name="vsrun_schema", node=VsrunConfig)
    install()
    launcher.register()


def plain_config(cfg: Any) -> dict[str, Any]:
    """The composed config as plain, resolved Python containers, without Hydra's own ``hydra`` node: the
    one input of :func:`validate`, :func:`episode_spec` and the conversions below (item access on plain
    dicts costs a fraction of OmegaConf's ~3-5 µs per attribute). A missing value (``???``) or a broken
    interpolation raises OmegaConf's error naming its key, as composing does."""
    # Top by top: resolving the ``hydra`` node (present in callbacks' configs) would need a running job.
    return {key: OmegaConf.to_container(value, resolve=True, throw_on_missing=True)
            if OmegaConf.is_config(value) else value for key in cfg if key != "hydra" for value in (cfg[key],)}


def _plain(cfg: Any) -> dict[str, Any]:
    """``cfg`` as :func:`plain_config` gives it: a DictConfig is converted once, at the public entry."""
    return cfg if isinstance(cfg, dict) else plain_config(cfg)


def _proximity(c: dict[str, Any], key: str) -> ProximityParams:
    try:
        return ProximityParams(rho1=float(c["rho1"]), rho2=float(c["rho2"]), alpha=float(c["alpha"]), form=c["form"])
    except ConfigError as e:
        raise ConfigError(f"{key}: {str(e).removeprefix('proximity: ').removeprefix('proximity.')}") from None


def controller_params(cfg: Any) -> ControllerParams:
    """ControllerParams from the composed config (``controller`` and ``gains`` nodes)."""
    cfg = _plain(cfg)
    c, g = cfg["controller"], cfg["gains"]
    if c["kind"] not in controller_names():
        raise ConfigError(f"controller.kind: unknown controller {c['kind']!r} (valid: {', '.join(controller_names())})")
    return ControllerParams(
        kind=c["kind"], gains=Gains(gamma1=float(g["gamma1"]), gamma2=float(g["gamma2"])),
        nu1=_proximity(c["nu1"], "controller.nu1"), nu2=_proximity(c["nu2"], "controller.nu2"),
        repulsion=RepulsionParams(v_max=float(c["v_max"]), pivot=bool(c["pivot"])),
        abandon_threshold=float(c["abandon_threshold"]), posture_gain=float(c["posture_gain"]),
        anticipation_s=float(c["anticipation_s"]), joint_limit_gain=float(c["joint_limit_gain"]),
        joint_limit_band=float(c["joint_limit_band"]), fov_guard_px=float(c["fov_guard_px"]),
        pinv=DampedPinv(eps=float(c["pinv_eps"]), lambda_max=float(c["pinv_lambda_max"])),
        barriers=BarrierParams(**{f.name: float(c["barriers"][f.name]) for f in fields(BarrierParams)}),
        qp=QpWeights(**{f.name: float(c["qp"][f.name]) for f in fields(QpWeights)}),
    )


def scene_spec(cfg: Any) -> SceneSpec:
    """The MuJoCo scene of the composed config (target, camera mount, obstacles, physics step, robot)."""
    cfg = _plain(cfg)
    t, c = cfg["target"], cfg["camera"]
    return SceneSpec(
        target=TargetSpec(width=float(t["width"]), height=float(t["height"]), center=np.array(t["center"], dtype=float),
                          yaw_deg=float(t["yaw_deg"]), corners=t["corners"] or None),
        camera=CameraMount(offset=np.array(c["offset"], dtype=float), fovy_deg=float(c["fovy_deg"]),
                           width=int(c["width"]), height=int(c["height"])),
        obstacles=obstacles_from_config(cfg["scenario"]["obstacles"]),
        arms=human_arms_from_config(cfg["scenario"]["arms"]),
        physics_dt=float(cfg["sim"]["physics_dt"]),
        robot=cfg["robot"]["name"],
    )


def planner(cfg: Any, params: ControllerParams) -> Planner:
    """The planner of the desired kept features (``planner``; ``auto``: fuzzy when a rule set is on)."""
    cfg = _plain(cfg)
    choice = cfg["planner"]
    fuzzy_on = bool(cfg["fuzzy"].get("enabled", False))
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

    return fuzzy_planner_from_config(cfg["fuzzy"])


@functools.cache
def _conf_yaml(group: str, option: str) -> dict:
    """A stored option of ``conf/`` (the installed vsrun.conf package), as plain YAML."""
    return yaml.safe_load(files("vsrun.conf").joinpath(group, f"{option}.yaml").read_text())


def joint_configurations(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(q_des, q_init) of the composed config.

    conf/robot/*.yaml stores them for the default target pose and camera mount (conf/target/rectangle.yaml,
    conf/camera/default.yaml). A run that moves the target (``target.center``, ``target.yaw_deg``,
    ``target.depth_des``) or the mount (``camera.offset``) gets them solved again by IK
    (:func:`vsrun.sim.ik.case_study_configurations`, cached), unless it sets ``robot.q_des``/``q_init``
    itself; the target's size and shape do not move the desired pose.
    """
    cfg = _plain(cfg)
    robot = cfg["robot"]
    given = np.array(robot["q_des"], dtype=float), np.array(robot["q_init"], dtype=float)
    if robot["name"] not in ("lwr4", "camera"):
        return given
    t, stored_t = cfg["target"], _conf_yaml("target", "rectangle")
    pose = (tuple(float(v) for v in t["center"]), float(t["yaw_deg"]), float(t["depth_des"]))
    offset = tuple(float(v) for v in cfg["camera"]["offset"])
    moved = pose != (tuple(stored_t["center"]), stored_t["yaw_deg"], stored_t["depth_des"])
    if robot["name"] == "lwr4":
        moved |= offset != tuple(_conf_yaml("camera", "default")["offset"])
    stored_q = _conf_yaml("robot", robot["name"])
    own = robot["q_des"] != stored_q["q_des"] or robot["q_init"] != stored_q["q_init"]
    if not moved or own:
        return given
    from vsrun.sim.ik import case_study_configurations

    model = str(resolve_model_path(robot["model"])) if robot["name"] == "lwr4" else None
    q_des, q_init = case_study_configurations(robot["name"], pose[0], pose[1], pose[2], offset, model)
    return np.array(q_des), np.array(q_init)


def episode_spec(cfg: Any) -> EpisodeSpec:
    """The one conversion of a composed config (a DictConfig, or :func:`plain_config` of one) to the typed
    episode the core runs."""
    cfg = _plain(cfg)
    robot, c, record = cfg["robot"], cfg["camera"], cfg["record"]
    if robot["name"] not in ROBOTS:
        raise ConfigError(f"robot.name: unknown robot {robot['name']!r} (valid: {', '.join(ROBOTS)})")
    params = controller_params(cfg)
    q_des, q_init = joint_configurations(cfg)
    return EpisodeSpec(
        scene=scene_spec(cfg),
        q_des=q_des,
        q_init=q_init,
        features=cfg["features"]["name"],
        controller=params,
        estimator=EstimatorSpec(mode=cfg["estimator"]["mode"], depth=cfg["estimator"]["depth"],
                                z_des=float(cfg["target"]["depth_des"])),
        planner=planner(cfg, params),
        sensor=SensorSpec(source=c["source"], pixel_noise_std=float(c["pixel_noise_std"]),
                          frame_stride=int(record["decimate"]) if record["mode"] != "off" else 0),
        model=resolve_model_path(robot["model"]) if robot["name"] == "lwr4" else DEFAULT_MJCF,
        duration_s=float(cfg["scenario"]["duration_s"]),
        control_rate_hz=float(cfg["sim"]["control_rate_hz"]),
        ramp_s=float(cfg["task"]["ramp_s"]),
        seed=int(cfg["seed"]),
        sensing=SensingParams(**cfg["sensing"]),
        metrics=MetricSettings(convergence_tol=float(cfg["metrics"]["convergence_tol"]),
                               relaxed_nu2=float(cfg["metrics"]["relaxed_nu2"])),
    )


def snapshot_settings(cfg: Any) -> SnapshotSettings:
    """The snapshot figure's instants and view (``record.snapshots``)."""
    c = _plain(cfg)["record"]["snapshots"]
    view = SnapshotView(lookat=tuple(float(x) for x in c["lookat"]), distance=float(c["distance"]),
                        azimuth=float(c["azimuth"]), elevation=float(c["elevation"]), width=int(c["width"]),
                        height=int(c["height"]))
    return SnapshotSettings(times_s=tuple(float(t) for t in c["times_s"]), count=int(c["count"]), view=view)


def compose_spec(preset: str | None = None, overrides: list[str] | tuple[str, ...] = ()) -> EpisodeSpec:
    """Compose ``conf/`` like the CLI (``preset``: case1, case2 or None), validate, convert to a spec."""
    from vsrun.app.inspect import compose_config

    return episode_spec(compose_config(preset, list(overrides)))


def _check(cond: bool, key: str, msg: str) -> None:
    if not cond:
        raise ConfigError(f"{key}: {msg}")


MAX_CONTROL_STEPS = 10**7  # the timeseries is preallocated: 28 h at 100 Hz
MAX_PHYSICS_PER_CONTROL = 10**4
MAX_IMAGE_PX = 16384


def _non_finite_key(value: Any, key: str) -> str | None:
    """The first key at or under ``value`` (a plain container: walking OmegaConf nodes one by one took
    3 % of a sweep job) whose value is a NaN or an infinity (no config value may be)."""
    if isinstance(value, dict):
        children = ((f"{key}.{k}", v) for k, v in value.items())
    elif isinstance(value, list):
        children = ((f"{key}[{i}]", v) for i, v in enumerate(value))
    else:
        return key if isinstance(value, float) and not math.isfinite(value) else None
    return next((found for k, child in children if (found := _non_finite_key(child, k))), None)


def _numbers(values: Any) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def validate(cfg: Any) -> None:
    """Every check that the schema's types cannot express; raises ConfigError naming the key. ``cfg``: a
    DictConfig or :func:`plain_config` of one."""
    from vsrun.vision.estimator import DEPTH_SOURCES, ESTIMATOR_MODES
    from vsrun.vision.features import FEATURE_SET_NAMES

    cfg = _plain(cfg)
    for top, value in cfg.items():
        bad = _non_finite_key(value, top)
        _check(bad is None, str(bad), "must be a finite number")
    features, fuzzy, record, camera = cfg["features"], cfg["fuzzy"], cfg["record"], cfg["camera"]
    scenario, sim, target, robot = cfg["scenario"], cfg["sim"], cfg["target"], cfg["robot"]
    _check(cfg["seed"] >= 0, "seed", f"must be >= 0, got {cfg['seed']}")
    _check(features["name"] in FEATURE_SET_NAMES, "features.name",
           f"unknown feature set {features['name']!r} (valid: {', '.join(FEATURE_SET_NAMES)})")
    enabled = fuzzy.get("enabled", False)
    _check(isinstance(enabled, bool), "fuzzy.enabled", f"must be true or false, got {enabled!r}")
    _check(not enabled or len(fuzzy) > 1, "fuzzy.enabled",
           "true needs a rule set: choose one with fuzzy=on or fuzzy=aggressive")
    _check(cfg["planner"] in PLANNERS, "planner",
           f"unknown planner {cfg['planner']!r} (valid: {', '.join(PLANNERS)})")
    _check(record["mode"] in RECORD_MODES, "record.mode",
           f"unknown mode {record['mode']!r} (valid: {', '.join(RECORD_MODES)})")
    _check(record["decimate"] >= 1, "record.decimate", f"must be >= 1, got {record['decimate']}")
    _check(camera["source"] in CAMERA_SOURCES, "camera.source",
           f"unknown source {camera['source']!r} (valid: {', '.join(CAMERA_SOURCES)})")
    for key, valid in (("mode", ESTIMATOR_MODES), ("depth", DEPTH_SOURCES)):
        value = cfg["estimator"][key]
        _check(value in valid, f"estimator.{key}", f"unknown {key} {value!r} (valid: {', '.join(valid)})")
    _check(0.0 < camera["fovy_deg"] < 170.0, "camera.fovy_deg", f"must be in (0, 170), got {camera['fovy_deg']}")
    for key in ("width", "height"):
        _check(0 < camera[key] <= MAX_IMAGE_PX, f"camera.{key}", f"must be in 1..{MAX_IMAGE_PX} px, "
               f"got {camera[key]}")
    _check(camera["pixel_noise_std"] >= 0.0, "camera.pixel_noise_std", "must be >= 0")
    _check(scenario["duration_s"] > 0.0, "scenario.duration_s", f"must be positive, got {scenario['duration_s']}")
    _check(sim["physics_dt"] > 0.0, "sim.physics_dt", f"must be positive, got {sim['physics_dt']}")
    _check(sim["control_rate_hz"] > 0.0, "sim.control_rate_hz", "must be positive")
    steps = scenario["duration_s"] * sim["control_rate_hz"]
    _check(steps <= MAX_CONTROL_STEPS, "scenario.duration_s",
           f"{steps:.3g} control steps is too long (at most {MAX_CONTROL_STEPS:.0e}: the timeseries is preallocated)")
    ratio = 1.0 / (sim["control_rate_hz"] * sim["physics_dt"])
    _check(abs(ratio - round(ratio)) < 1e-6 and round(ratio) >= 1, "sim.control_rate_hz, sim.physics_dt",
           f"the control period must be a whole number of physics steps (got {ratio:g})")
    _check(ratio <= MAX_PHYSICS_PER_CONTROL, "sim.control_rate_hz, sim.physics_dt",
           f"{ratio:.3g} physics steps per control period (at most {MAX_PHYSICS_PER_CONTROL})")
    _check(target["depth_des"] > 0.0, "target.depth_des", "must be positive")
    for key in ("width", "height"):
        _check(target[key] > 0.0, f"target.{key}", f"must be positive, got {target[key]}")
    _check(cfg["task"]["ramp_s"] >= 0.0, "task.ramp_s", f"must be >= 0, got {cfg['task']['ramp_s']}")
    _check(cfg["metrics"]["convergence_tol"] > 0.0, "metrics.convergence_tol", "must be positive")
    obstacles_from_config(scenario["obstacles"])  # every waypoint row, naming the bad one
    human_arms_from_config(scenario["arms"])
    SensingParams(**cfg["sensing"])
    for key in ("q_des", "q_init"):
        _check(len(robot[key]) > 0, f"robot.{key}", "is empty")
        _check(_numbers(robot[key]), f"robot.{key}", f"must be a list of numbers (rad), got {robot[key]}")
    for key, value, what in (("camera.offset", camera["offset"], "m, flange frame"),
                             ("target.center", target["center"], "m, world")):
        _check(len(value) == 3 and _numbers(value), key, f"needs 3 numbers ({what}), got {value}")
    snap = record["snapshots"]
    _check(len(snap["lookat"]) == 3 and _numbers(snap["lookat"]), "record.snapshots.lookat",
           f"needs 3 numbers (m, world), got {snap['lookat']}")
    _check(_numbers(snap["times_s"]), "record.snapshots.times_s",
           f"must be a list of times (s), got {snap['times_s']}")
    controller_params(cfg)
    snapshot_settings(cfg)
