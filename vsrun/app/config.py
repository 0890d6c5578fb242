"""Typed structured configs (registered in Hydra's ConfigStore) and their conversion to run parameters.

The nodes of the parameter classes (``controller``, ``gains``, ``metrics``, ``record.snapshots``, ``sensing``)
are generated from them (:func:`schema_of`), and built back from the composed config by :func:`params_of`:
the class is the one source of each key's name, type, default and check (``__post_init__``). Hydra checks
types and unknown keys against the schema when composing; :func:`validate` runs the other checks types
cannot express and raises :class:`vsrun.errors.ConfigError` naming the key, before an episode starts.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field, fields, is_dataclass, make_dataclass
from importlib.resources import files
from typing import Any, Literal, get_args, get_origin, get_type_hints

import numpy as np
import yaml
from hydra.core.config_store import ConfigStore
from omegaconf import OmegaConf

from vsrun.control.controllers import controller_class
from vsrun.control.params import ControllerParams, Gains
from vsrun.episode.metrics import MetricSettings
from vsrun.episode.spec import (
    CAMERA_FEATURES,
    CAMERA_SOURCES,
    EpisodeSpec,
    EstimatorSpec,
    SensorSpec,
    resolve_model_path,
)
from vsrun.errors import ConfigError
from vsrun.outputs.snapshots import SnapshotSettings
from vsrun.planning.base import Planner
from vsrun.planning.hold import HoldPlanner
from vsrun.robot.model import DEFAULT_MJCF
from vsrun.sensing.params import SensingParams
from vsrun.sim.obstacles import human_arms_from_config, obstacles_from_config
from vsrun.sim.scene import FREE_CAMERA, CameraMount, SceneSpec, TargetSpec
from vsrun.vision.camera_timing import CameraTiming

__all__ = [
    "ControllerConfig", "GainsConfig", "FeaturesConfig", "EstimatorConfig", "ObstacleConfig", "ScenarioConfig",
    "RobotConfig", "CameraConfig", "TargetConfig", "SnapshotsConfig", "RecordConfig", "SimConfig", "TaskConfig",
    "MetricsConfig", "SensingConfig", "VsrunConfig", "schema_of", "params_of", "register_configs", "plain_config",
    "controller_params", "validate", "scene_spec", "planner", "joint_configurations", "episode_spec",
    "snapshot_settings", "compose_config", "compose_spec", "PLANNERS", "RECORD_MODES", "CAMERA_SOURCES",
]

PLANNERS = ("auto", "hold", "fuzzy", "gradient")
RECORD_MODES = ("off", "save", "spawn", "connect")


def _config_fields(params: type, prefix: str = "") -> Iterator[tuple[str, tuple, Any]]:
    """(config key, path of fields, type) of every configurable field of the parameter class ``params``:
    its ``init`` fields without ``config: False`` metadata; a nested class with ``config_prefix`` metadata
    gives its own fields in its place, prefixed."""
    hints = get_type_hints(params)
    for f in fields(params):
        if not f.init or f.metadata.get("config", True) is False:
            continue
        inner = f.metadata.get("config_prefix")
        if inner is None:
            yield prefix + f.name, (f.name,), hints[f.name]
        else:
            for key, path, hint in _config_fields(hints[f.name], prefix + inner):
                yield key, (f.name, *path), hint


def _node_type(hint: Any) -> Any:
    """The OmegaConf type of a field's annotation: Literal choices are strings (the parameter class checks
    them), tuples are lists."""
    if get_origin(hint) is Literal:
        return type(get_args(hint)[0])
    if get_origin(hint) is tuple:
        return list[get_args(hint)[0]]
    return hint


def _node_values(params: Any) -> dict[str, Any]:
    """The config node of the parameter object ``params``, as keyword arguments of its schema."""
    values = {}
    for key, path, hint in _config_fields(type(params)):
        value = functools.reduce(getattr, path, params)
        if is_dataclass(hint):
            value = schema_of(hint)(**_node_values(value))
        values[key] = list(value) if isinstance(value, tuple) else value
    return values


@functools.cache
def schema_of(params: type, name: str | None = None) -> type:
    """The Hydra schema node of a frozen parameter class (``name``: ``FooParams`` gives ``FooConfig``): its
    configurable fields (:func:`_config_fields`) with their types and the class's defaults, a nested
    class as a node of its own whose defaults are the enclosing class's (``nu2``)."""
    name = name or params.__name__.removesuffix("Params") + "Config"
    defaults = _node_values(params())
    spec = []
    for key, _, hint in _config_fields(params):
        value = defaults[key]
        if is_dataclass(hint):
            spec.append((key, type(value), field(default_factory=functools.partial(copy.deepcopy, value))))
        elif isinstance(value, list):
            spec.append((key, _node_type(hint), field(default_factory=functools.partial(list, value))))
        else:
            spec.append((key, _node_type(hint), field(default=value)))
    schema = make_dataclass(name, spec)
    schema.__module__ = __name__  # pickled by reference (joblib and Ray launchers ship configs to workers)
    globals()[name] = schema
    return schema


def params_of(params: type, node: dict[str, Any], key: str, prefix: str = "", **given: Any) -> Any:
    """The parameter object of the plain config ``node`` at ``key`` (``given``: fields that come from
    another node, as ``gains``). The class's own check names the key; a message that does not (a nested
    class's) gets the key in front."""
    hints = get_type_hints(params)
    kwargs = dict(given)
    for f in fields(params):
        if not f.init or f.name in given or f.metadata.get("config", True) is False:
            continue
        hint, inner = hints[f.name], f.metadata.get("config_prefix")
        if inner is not None:
            kwargs[f.name] = params_of(hint, node, key, prefix + inner)
        elif is_dataclass(hint):
            kwargs[f.name] = params_of(hint, node[prefix + f.name], f"{key}.{prefix}{f.name}")
        else:
            value = node[prefix + f.name]
            kwargs[f.name] = tuple(value) if get_origin(hint) is tuple else value
    try:
        return params(**kwargs)
    except ConfigError as e:
        if str(e).startswith(key):
            raise
        raise ConfigError(f"{key}: {e}") from None


ControllerConfig = schema_of(ControllerParams)  # vsrun.control.params.ControllerParams
GainsConfig = schema_of(Gains)  # vsrun.control.params.Gains
MetricsConfig = schema_of(MetricSettings, "MetricsConfig")  # vsrun.episode.metrics.MetricSettings
SnapshotsConfig = schema_of(SnapshotSettings, "SnapshotsConfig")  # vsrun.outputs.snapshots.SnapshotSettings
SensingConfig = schema_of(SensingParams, "SensingConfig")  # vsrun.sensing.params.SensingParams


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
    """conf/robot/<name>.yaml: the arm's model file, its case-study configurations, the IK seed posture they
    are solved from and the obstacles of its case studies (``cases.case1``: conf/scenario/case1.yaml reads
    them), placed for its geometry."""

    name: str = "lwr4"
    model: str = "lwr4.xml"
    q_des: list[float] = field(default_factory=list)
    q_init: list[float] = field(default_factory=list)
    ik_seed: list[float] = field(default_factory=list)
    cases: dict[str, list[ObstacleConfig]] = field(default_factory=dict)


@dataclass
class CameraConfig:
    fovy_deg: float = 60.0
    width: int = 640
    height: int = 480
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    source: str = "model"  # "model": analytic projection of the corners; "image": rendered frames
    pixel_noise_std: float = 0.0  # px, Gaussian noise on the measured corners (seeded)
    features: str = "region"  # camera.source=image measures the target's "region" (pixel moments) or "markers"
    rate_hz: float = 0.0  # frames per second; 0: one at every control step
    latency_frames: int = 0  # whole frames from a frame's capture to its use
    exposure_s: float = 0.0  # s, a frame averages the renders over its exposure (motion blur); 0: none
    between_frames: str = "predict"  # features between frames: "predict" (s + L xi) or "hold"
    focal_scale: float = 1.0  # assumed / true focal length (intrinsics error of the pipeline)
    principal_offset_px: list[float] = field(default_factory=lambda: [0.0, 0.0])  # assumed - true (u, v)
    occlusion_check: bool = True  # reject occluded frames (shape and area); false: take every frame found
    occlusion_area_tol: float = 0.05  # a region this much smaller than predicted is occluded
    occlusion_max_s: float = 2.0  # s, occluded longer: the target is lost


@dataclass
class TargetConfig:
    width: float = 0.16
    height: float = 0.10
    center: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.3])
    yaw_deg: float = 0.0
    depth_des: float = 0.2422
    corners: list[Any] = field(default_factory=list)  # [[x, y], ...] target frame; empty: the rectangle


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


@functools.cache  # once per process: storing the schema builds it, and every composition calls this
def register_configs() -> None:
    """The schema (``vsrun_schema``, named by conf/config.yaml's defaults) in Hydra's config store."""
    ConfigStore.instance().store(name="vsrun_schema", node=VsrunConfig)


def plain_config(cfg: Any) -> dict[str, Any]:
    """The composed config as plain, resolved Python containers, without Hydra's own ``hydra`` node: the
    one input of :func:`validate`, :func:`episode_spec` and the conversions below (item access on plain
    dicts costs a fraction of OmegaConf's attribute access). A missing value (``???``) or a broken
    interpolation raises OmegaConf's error naming its key, as composing does."""
    # Top by top: resolving the ``hydra`` node (present in callbacks' configs) would need a running job.
    return {key: OmegaConf.to_container(value, resolve=True, throw_on_missing=True)
            if OmegaConf.is_config(value) else value for key in cfg if key != "hydra" for value in (cfg[key],)}


def _plain(cfg: Any) -> dict[str, Any]:
    """``cfg`` as :func:`plain_config` gives it: a DictConfig is converted once, at the public entry."""
    return cfg if isinstance(cfg, dict) else plain_config(cfg)


def controller_params(cfg: Any) -> ControllerParams:
    """ControllerParams from the composed config (``controller`` and ``gains`` nodes)."""
    cfg = _plain(cfg)
    params = params_of(ControllerParams, cfg["controller"], "controller", gains=params_of(Gains, cfg["gains"], "gains"))
    controller_class(params.kind)  # an unknown controller.kind fails here, before an episode starts
    return params


def scene_spec(cfg: Any) -> SceneSpec:
    """The MuJoCo scene of the composed config (target, camera mount, obstacles, physics step, robot)."""
    cfg = _plain(cfg)
    t, c = cfg["target"], cfg["camera"]
    return SceneSpec(
        target=TargetSpec(width=float(t["width"]), height=float(t["height"]), center=np.array(t["center"], dtype=float),
                          yaw_deg=float(t["yaw_deg"]), corners=t["corners"] or None,
                          markers=not (c["source"] == "image" and c["features"] == "region")),
        camera=CameraMount(offset=np.array(c["offset"], dtype=float), fovy_deg=float(c["fovy_deg"]),
                           width=int(c["width"]), height=int(c["height"])),
        obstacles=obstacles_from_config(cfg["scenario"]["obstacles"]),
        arms=human_arms_from_config(cfg["scenario"]["arms"]),
        physics_dt=float(cfg["sim"]["physics_dt"]),
        robot=cfg["robot"]["name"],
        model=_model_path(cfg["robot"]),
    )


def _model_path(robot: dict[str, Any]):
    """The arm's MJCF (the default model for the free camera, whose housing it supplies)."""
    return DEFAULT_MJCF if robot["name"] == FREE_CAMERA else resolve_model_path(robot["model"])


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
    t, stored_t = cfg["target"], _conf_yaml("target", "rectangle")
    pose = (tuple(float(v) for v in t["center"]), float(t["yaw_deg"]), float(t["depth_des"]))
    offset = tuple(float(v) for v in cfg["camera"]["offset"])
    moved = pose != (tuple(stored_t["center"]), stored_t["yaw_deg"], stored_t["depth_des"])
    arm = robot["name"] != FREE_CAMERA
    if arm:
        moved |= offset != tuple(_conf_yaml("camera", "default")["offset"])
    try:
        stored_q = _conf_yaml("robot", robot["name"])
        own = robot["q_des"] != stored_q["q_des"] or robot["q_init"] != stored_q["q_init"]
    except FileNotFoundError:  # a robot config from outside conf/: its q are for the default pose too
        own = False
    if not moved or own:
        return given
    from vsrun.sim.ik import case_study_configurations

    if arm and not robot["ik_seed"]:
        raise ConfigError("robot.ik_seed: is empty; the moved target or camera needs it to solve robot.q_des")
    model = str(resolve_model_path(robot["model"])) if arm else None
    seed = tuple(float(v) for v in robot["ik_seed"]) if arm else None
    q_des, q_init = case_study_configurations(robot["name"], pose[0], pose[1], pose[2], offset, model, seed)
    return np.array(q_des), np.array(q_init)


def episode_spec(cfg: Any) -> EpisodeSpec:
    """The one conversion of a composed config (a DictConfig, or :func:`plain_config` of one) to the typed
    episode the core runs."""
    cfg = _plain(cfg)
    c, record = cfg["camera"], cfg["record"]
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
                          frame_stride=int(record["decimate"]) if record["mode"] != "off" else 0,
                          features=c["features"], focal_scale=float(c["focal_scale"]),
                          principal_offset_px=tuple(float(v) for v in c["principal_offset_px"]),
                          occlusion_check=bool(c["occlusion_check"]), occlusion_area_tol=float(c["occlusion_area_tol"]),
                          occlusion_max_s=float(c["occlusion_max_s"]),
                          timing=CameraTiming(rate_hz=float(c["rate_hz"]), latency_frames=int(c["latency_frames"]),
                                              exposure_s=float(c["exposure_s"]),
                                              between_frames=c["between_frames"])),
        duration_s=float(cfg["scenario"]["duration_s"]),
        control_rate_hz=float(cfg["sim"]["control_rate_hz"]),
        ramp_s=float(cfg["task"]["ramp_s"]),
        seed=int(cfg["seed"]),
        sensing=params_of(SensingParams, cfg["sensing"], "sensing"),
        metrics=params_of(MetricSettings, cfg["metrics"], "metrics"),
    )


def snapshot_settings(cfg: Any) -> SnapshotSettings:
    """The snapshot figure's instants and view (``record.snapshots``)."""
    return params_of(SnapshotSettings, _plain(cfg)["record"]["snapshots"], "record.snapshots")


def compose_config(preset: str | None, overrides: list[str]) -> Any:
    """The composed, validated config of a preset (Hydra's compose API: no run directory is made)."""
    from hydra import compose, initialize_config_module

    register_configs()
    with initialize_config_module("vsrun.conf", version_base="1.3"):
        cfg = compose("config", overrides=([f"experiment={preset}"] if preset else []) + list(overrides))
    validate(cfg)
    return cfg


def compose_spec(preset: str | None = None, overrides: list[str] | tuple[str, ...] = ()) -> EpisodeSpec:
    """Compose ``conf/`` like the CLI (``preset``: case1, case2 or None), validate, convert to a spec."""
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
    _check(camera["features"] in CAMERA_FEATURES, "camera.features",
           f"unknown {camera['features']!r} (valid: {', '.join(CAMERA_FEATURES)})")
    _check(len(camera["principal_offset_px"]) == 2 and _numbers(camera["principal_offset_px"]),
           "camera.principal_offset_px", f"needs 2 numbers (u, v px), got {camera['principal_offset_px']}")
    _check(scenario["duration_s"] > 0.0, "scenario.duration_s", f"must be positive, got {scenario['duration_s']}")
    _check(sim["physics_dt"] > 0.0, "sim.physics_dt", f"must be positive, got {sim['physics_dt']}")
    _check(sim["control_rate_hz"] > 0.0, "sim.control_rate_hz", "must be positive")
    steps = scenario["duration_s"] * sim["control_rate_hz"]
    _check(steps <= MAX_CONTROL_STEPS, "scenario.duration_s * sim.control_rate_hz",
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
    obstacles_from_config(scenario["obstacles"])  # every waypoint row, naming the bad one
    human_arms_from_config(scenario["arms"])
    params_of(SensingParams, cfg["sensing"], "sensing")
    for key in ("q_des", "q_init"):
        _check(len(robot[key]) > 0, f"robot.{key}", "is empty")
        _check(_numbers(robot[key]), f"robot.{key}", f"must be a list of numbers (rad), got {robot[key]}")
    _check(_numbers(robot["ik_seed"]), "robot.ik_seed", f"must be a list of numbers (rad), got {robot['ik_seed']}")
    for key, value, what in (("camera.offset", camera["offset"], "m, flange frame"),
                             ("target.center", target["center"], "m, world")):
        _check(len(value) == 3 and _numbers(value), key, f"needs 3 numbers ({what}), got {value}")
    controller_params(cfg)
    params_of(MetricSettings, cfg["metrics"], "metrics")
    snapshot_settings(cfg)
