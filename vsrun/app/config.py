"""Typed structured configs (registered in Hydra's ConfigStore) and their conversion to run parameters.

Every node of the schema is generated from a parameter class of the layer that uses it (:func:`schema_of`;
``camera`` from :class:`vsrun.episode.spec.CameraParams`, ``target`` from :class:`vsrun.sim.scene.TargetSpec`,
...), and built back from the composed config by :func:`params_of`: the class is the one source of each key's
name, type, default and check (``__post_init__``); the YAML of ``conf/`` only picks values. Hydra checks types
and unknown keys against the schema when composing; :func:`validate` builds every node, runs the checks
across nodes and raises :class:`vsrun.errors.ConfigError` naming the key, before an episode starts. Only the
top-level keys (``experiment_name``, ``seed``, ``planner``) and the fuzzy rule base (named inputs and rules,
checked by its own loader) are written here.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Iterator
from dataclasses import MISSING, dataclass, field, fields, is_dataclass, make_dataclass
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
    CameraParams,
    EpisodeSpec,
    EstimatorSpec,
    FeaturesParams,
    RobotParams,
    ScenarioParams,
    SensorSpec,
    SimParams,
    TaskParams,
    check_duration,
    resolve_model_path,
)
from vsrun.errors import ConfigError
from vsrun.outputs.settings import RecordSettings, recorded_spec
from vsrun.outputs.snapshots import SnapshotSettings
from vsrun.planning.base import Planner
from vsrun.planning.hold import HoldPlanner
from vsrun.robot.model import DEFAULT_MJCF
from vsrun.sensing.params import SensingParams
from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import FREE_CAMERA, SceneSpec, TargetSpec

__all__ = [
    "ControllerConfig", "GainsConfig", "FeaturesConfig", "EstimatorConfig", "ObstacleConfig", "ScenarioConfig",
    "RobotConfig", "CameraConfig", "TargetConfig", "SnapshotsConfig", "RecordConfig", "SimConfig", "TaskConfig",
    "MetricsConfig", "SensingConfig", "VsrunConfig", "schema_of", "params_of", "register_configs", "plain_config",
    "controller_params", "validate", "scene_spec", "planner", "joint_configurations", "episode_spec",
    "snapshot_settings", "compose_config", "compose_spec", "PLANNERS",
]

PLANNERS = ("auto", "hold", "fuzzy", "gradient")


def _config_fields(params: type, prefix: str = "") -> Iterator[tuple[str, tuple, Any]]:
    """(config key, path of fields, config type) of every configurable field of the parameter class
    ``params``: its ``init`` fields whose ``config`` metadata is not False or ``"key"`` (the field then gets
    the node's config path, for its messages); a nested class with ``config_prefix`` metadata gives its own
    fields in its place, prefixed. ``config_type`` metadata gives the config type of a field whose class
    holds another (an array given as a list)."""
    hints = get_type_hints(params)
    for f in fields(params):
        if not f.init or f.metadata.get("config", True) is not True:
            continue
        inner = f.metadata.get("config_prefix")
        if inner is None:
            yield prefix + f.name, (f.name,), f.metadata.get("config_type", hints[f.name])
        else:
            for key, path, hint in _config_fields(hints[f.name], prefix + inner):
                yield key, (f.name, *path), hint


def _items(hint: Any) -> Any:
    """The item type of a sequence annotation (``tuple[float, ...]``, ``tuple[float, float]``, ``list[X]``)."""
    return get_args(hint)[0]


def _node_type(hint: Any) -> Any:
    """The OmegaConf type of a field's config type: Literal choices are strings (the parameter class checks
    them), tuples are lists, a parameter class is its schema node."""
    origin = get_origin(hint)
    if origin is Literal:
        return type(get_args(hint)[0])
    if origin in (tuple, list):
        return list[_node_type(_items(hint))]
    if origin is dict:
        return dict[get_args(hint)[0], _node_type(get_args(hint)[1])]
    return schema_of(hint) if is_dataclass(hint) else hint


def _node_value(value: Any, hint: Any = None) -> Any:
    """A parameter value as its config node (of config type ``hint``) holds it; None in a list is empty."""
    if is_dataclass(value):
        return schema_of(type(value))(**{key: _node_value(functools.reduce(getattr, path, value), hint)
                                         for key, path, hint in _config_fields(type(value))})
    if value is None and get_origin(hint) in (list, tuple):
        return []
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | list):
        return [_node_value(v) for v in value]
    if isinstance(value, dict):
        return {k: _node_value(v) for k, v in value.items()}
    return value


def _default(params: type, path: tuple) -> Any:
    """The default of the configurable field at ``path`` of ``params`` (MISSING: the config must give it)."""
    f = next(f for f in fields(params) if f.name == path[0])
    if f.default is not MISSING:
        value = f.default
    elif f.default_factory is not MISSING:
        value = f.default_factory()
    else:
        return MISSING
    return functools.reduce(getattr, path[1:], value)


@functools.cache
def schema_of(params: type, name: str | None = None) -> type:
    """The Hydra schema node of a parameter class (``name``: ``FooParams`` gives ``FooConfig``): its
    configurable fields (:func:`_config_fields`) with their types and the class's defaults (a field without
    one is ``???``, mandatory); a nested class is a node of its own whose defaults are the enclosing
    class's (``nu2``), a tuple of them a list of nodes."""
    name = name or params.__name__.removesuffix("Params").removesuffix("Spec") + "Config"
    spec = []
    for key, path, hint in _config_fields(params):
        value = _default(params, path)
        if value is not MISSING:
            value = _node_value(value, hint)
        if isinstance(value, list | dict) or is_dataclass(value):
            spec.append((key, _node_type(hint), field(default_factory=functools.partial(copy.deepcopy, value))))
        else:
            spec.append((key, _node_type(hint), field(default="???" if value is MISSING else value)))
    schema = make_dataclass(name, spec)
    schema.__module__ = __name__  # pickled by reference (joblib and Ray launchers ship configs to workers)
    globals()[name] = schema
    return schema


def _param_value(hint: Any, value: Any, key: str) -> Any:
    """The parameter value of the plain config ``value`` at ``key``, of type ``hint``."""
    origin = get_origin(hint)
    if is_dataclass(hint):
        return params_of(hint, value, key)
    if origin is tuple or origin is list:
        item = _items(hint)
        if is_dataclass(item):
            return tuple(params_of(item, v, f"{key}[{i}]") for i, v in enumerate(value))
        return tuple(value) if origin is tuple else value
    if origin is dict:
        return {k: _param_value(get_args(hint)[1], v, f"{key}.{k}") for k, v in value.items()}
    return value


def params_of(params: type, node: dict[str, Any], key: str, prefix: str = "", **given: Any) -> Any:
    """The parameter object of the plain config ``node`` at ``key`` (``given``: fields that come from
    another node, as ``gains``). The class's own check names the key; a message that does not (a nested
    class's) gets the key in front."""
    hints = get_type_hints(params)
    kwargs = dict(given)
    for f in fields(params):
        config = f.metadata.get("config", True)
        if not f.init or f.name in given or config is False:
            continue
        inner = f.metadata.get("config_prefix")
        if config == "key":
            kwargs[f.name] = key
        elif inner is not None:
            kwargs[f.name] = params_of(hints[f.name], node, key, prefix + inner)
        else:
            kwargs[f.name] = _param_value(hints[f.name], node[prefix + f.name], f"{key}.{prefix}{f.name}")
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
FeaturesConfig = schema_of(FeaturesParams)  # vsrun.episode.spec.FeaturesParams
EstimatorConfig = schema_of(EstimatorSpec)  # vsrun.episode.spec.EstimatorSpec
ObstacleConfig = schema_of(ObstacleSpec)  # vsrun.sim.obstacles.ObstacleSpec
ScenarioConfig = schema_of(ScenarioParams)  # vsrun.episode.spec.ScenarioParams
RobotConfig = schema_of(RobotParams)  # vsrun.episode.spec.RobotParams
CameraConfig = schema_of(CameraParams)  # vsrun.episode.spec.CameraParams (CameraMount, SensorSpec, CameraTiming)
TargetConfig = schema_of(TargetSpec)  # vsrun.sim.scene.TargetSpec
RecordConfig = schema_of(RecordSettings, "RecordConfig")  # vsrun.outputs.settings.RecordSettings
SimConfig = schema_of(SimParams)  # vsrun.episode.spec.SimParams
TaskConfig = schema_of(TaskParams)  # vsrun.episode.spec.TaskParams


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
    fuzzy: dict[str, Any] = field(default_factory=dict)  # a rule base: validated by the planner's own loader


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


def _target(cfg: dict[str, Any], sensor: SensorSpec) -> TargetSpec:
    """The target, with its corner markers unless the camera segments its bare region."""
    return params_of(TargetSpec, cfg["target"], "target",
                     markers=not (sensor.source == "image" and sensor.features == "region"))


def scene_spec(cfg: Any) -> SceneSpec:
    """The MuJoCo scene of the composed config (target, camera mount, obstacles, physics step, robot)."""
    cfg = _plain(cfg)
    camera = params_of(CameraParams, cfg["camera"], "camera")
    return _scene(cfg, camera, _target(cfg, camera.sensor))


def _scene(cfg: dict[str, Any], camera: CameraParams, target: TargetSpec) -> SceneSpec:
    scenario = params_of(ScenarioParams, cfg["scenario"], "scenario")
    robot = params_of(RobotParams, cfg["robot"], "robot")
    return SceneSpec(target=target, camera=camera.mount, obstacles=list(scenario.obstacles), arms=list(scenario.arms),
                     physics_dt=params_of(SimParams, cfg["sim"], "sim").physics_dt, robot=robot.name,
                     model=_model_path(robot))


def _model_path(robot: RobotParams):
    """The arm's MJCF (the default model for the free camera, whose housing it supplies)."""
    return DEFAULT_MJCF if robot.name == FREE_CAMERA else resolve_model_path(robot.model)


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
def _stored(group: str, option: str, params: type) -> Any:
    """The parameters of a stored option of ``conf/`` (the installed vsrun.conf package): its YAML over the
    defaults of the group's parameter class ``params``."""
    node = yaml.safe_load(files("vsrun.conf").joinpath(group, f"{option}.yaml").read_text()) or {}
    return params_of(params, {**OmegaConf.to_container(OmegaConf.structured(schema_of(params))), **node}, group)


def joint_configurations(cfg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(q_des, q_init) of the composed config.

    conf/robot/*.yaml stores them for the default target pose and camera mount (conf/target/rectangle.yaml,
    conf/camera/default.yaml). A run that moves the target (``target.center``, ``target.yaw_deg``,
    ``target.depth_des``) or the mount (``camera.offset``) gets them solved again by IK
    (:func:`vsrun.sim.ik.case_study_configurations`, cached), unless it sets ``robot.q_des``/``q_init``
    itself; the target's size and shape do not move the desired pose.
    """
    cfg = _plain(cfg)
    robot = params_of(RobotParams, cfg["robot"], "robot")
    given = np.array(robot.q_des, dtype=float), np.array(robot.q_init, dtype=float)
    t, stored_t = params_of(TargetSpec, cfg["target"], "target"), _stored("target", "rectangle", TargetSpec)
    pose = (tuple(float(v) for v in t.center), float(t.yaw_deg), float(t.depth_des))
    offset = tuple(float(v) for v in cfg["camera"]["offset"])
    moved = pose != (tuple(stored_t.center), stored_t.yaw_deg, stored_t.depth_des)
    arm = robot.name != FREE_CAMERA
    if arm:
        moved |= offset != tuple(_stored("camera", "default", CameraParams).mount.offset)
    try:
        stored_q = _stored("robot", robot.name, RobotParams)
        own = robot.q_des != stored_q.q_des or robot.q_init != stored_q.q_init
    except FileNotFoundError:  # a robot config from outside conf/: its q are for the default pose too
        own = False
    if not moved or own:
        return given
    from vsrun.sim.ik import case_study_configurations

    if arm and not robot.ik_seed:
        raise ConfigError("robot.ik_seed: is empty; the moved target or camera needs it to solve robot.q_des")
    model = str(resolve_model_path(robot.model)) if arm else None
    seed = robot.ik_seed if arm else None
    q_des, q_init = case_study_configurations(robot.name, pose[0], pose[1], pose[2], offset, model, seed)
    return np.array(q_des), np.array(q_init)


def episode_spec(cfg: Any) -> EpisodeSpec:
    """The one conversion of a composed config (a DictConfig, or :func:`plain_config` of one) to the typed
    episode the core runs."""
    cfg = _plain(cfg)
    camera = params_of(CameraParams, cfg["camera"], "camera")
    record = params_of(RecordSettings, cfg["record"], "record")
    target = _target(cfg, camera.sensor)
    params = controller_params(cfg)
    q_des, q_init = joint_configurations(cfg)
    return recorded_spec(EpisodeSpec(
        scene=_scene(cfg, camera, target),
        q_des=q_des,
        q_init=q_init,
        features=params_of(FeaturesParams, cfg["features"], "features").name,
        controller=params,
        estimator=params_of(EstimatorSpec, cfg["estimator"], "estimator", z_des=target.depth_des),
        planner=planner(cfg, params),
        sensor=camera.sensor,
        duration_s=params_of(ScenarioParams, cfg["scenario"], "scenario").duration_s,
        control_rate_hz=params_of(SimParams, cfg["sim"], "sim").control_rate_hz,
        ramp_s=params_of(TaskParams, cfg["task"], "task").ramp_s,
        seed=int(cfg["seed"]),
        sensing=params_of(SensingParams, cfg["sensing"], "sensing"),
        metrics=params_of(MetricSettings, cfg["metrics"], "metrics"),
    ), record)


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


# The nodes of the parameter classes, in the order their checks run.
_NODES = (("features", FeaturesParams), ("record", RecordSettings), ("camera", CameraParams),
          ("estimator", EstimatorSpec), ("scenario", ScenarioParams), ("sim", SimParams), ("target", TargetSpec),
          ("task", TaskParams), ("sensing", SensingParams), ("robot", RobotParams), ("metrics", MetricSettings))


def validate(cfg: Any) -> None:
    """Every check before an episode starts, naming the key (ConfigError): no value is a NaN or an infinity,
    each node builds its parameter class (whose ``__post_init__`` holds the checks types cannot express), and
    the checks across nodes. ``cfg``: a DictConfig or :func:`plain_config` of one."""
    cfg = _plain(cfg)
    for top, value in cfg.items():
        bad = _non_finite_key(value, top)
        _check(bad is None, str(bad), "must be a finite number")
    fuzzy = cfg["fuzzy"]
    _check(cfg["seed"] >= 0, "seed", f"must be >= 0, got {cfg['seed']}")
    enabled = fuzzy.get("enabled", False)
    _check(isinstance(enabled, bool), "fuzzy.enabled", f"must be true or false, got {enabled!r}")
    _check(not enabled or len(fuzzy) > 1, "fuzzy.enabled",
           "true needs a rule set: choose one with fuzzy=on or fuzzy=aggressive")
    _check(cfg["planner"] in PLANNERS, "planner",
           f"unknown planner {cfg['planner']!r} (valid: {', '.join(PLANNERS)})")
    for key, params in _NODES:
        params_of(params, cfg[key], key)
    check_duration(cfg["scenario"]["duration_s"], cfg["sim"]["control_rate_hz"])
    controller_params(cfg)
