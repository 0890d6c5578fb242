"""vsrun: image-moment visual servoing with safe interaction (Sadeghian, Villani et al.).

The flat public API is this module's ``__all__``; a name is imported on first use, so ``import vsrun``
stays cheap. Subpackages are named after the architecture: ``vision`` (camera, moments, features),
``robot`` (Pinocchio kinematics), ``sim`` (MuJoCo world, case-study configurations), ``safety``
(proximity, repulsion), ``control`` (eq. 24 and baselines), ``planning`` (desired variance),
``episode`` (the loop, its time series and metrics; no Hydra), ``outputs`` (tables, recordings,
figures) and ``app`` (the Hydra application: config, CLI, sweeps, benchmark).

An episode without Hydra::

    import vsrun
    spec = vsrun.compose_spec("case1", ["controller=extended"])      # or build an EpisodeSpec by hand
    result = vsrun.run_episode(spec)
    result.metrics["min_distance_m"], result.frame()             # dict, pandas DataFrame
"""

from __future__ import annotations

import importlib
import logging
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from vsrun.errors import (
    ConfigError,
    EpisodeError,
    FeatureError,
    ModelError,
    PlannerError,
    VsrunError,
)
from vsrun.gl import choose_gl

# Headless by default: without a display and without MUJOCO_GL, an EGL or OSMesa platform is chosen here,
# before anything of vsrun imports MuJoCo (vsrun/gl.py).
choose_gl()

# PyOpenGL (imported by MuJoCo for EGL rendering) logs at INFO that an optional accelerator is missing;
# under Hydra's job logging that line would land in every run's output.
logging.getLogger("OpenGL").setLevel(logging.WARNING)

try:
    __version__ = version("vsrun")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

# public name -> module that defines it
_LAZY = {
    "run_episode": "vsrun.episode.loop",
    "Episode": "vsrun.episode.loop",
    "EpisodeResult": "vsrun.episode.loop",
    "EpisodeSpec": "vsrun.episode.spec",
    "EstimatorSpec": "vsrun.episode.spec",
    "SensorSpec": "vsrun.episode.spec",
    "MetricSettings": "vsrun.episode.metrics",
    "Timeseries": "vsrun.episode.timeseries",
    "SceneSpec": "vsrun.sim.scene",
    "TargetSpec": "vsrun.sim.scene",
    "CameraMount": "vsrun.sim.scene",
    "ObstacleSpec": "vsrun.sim.obstacles",
    "World": "vsrun.sim.world",
    "ControllerParams": "vsrun.control.params",
    "Gains": "vsrun.control.params",
    "ProximityParams": "vsrun.safety.proximity",
    "RepulsionParams": "vsrun.safety.repulsion",
    "HoldPlanner": "vsrun.planning.hold",
    "GradientPlanner": "vsrun.planning.gradient",
    "FuzzyPlanner": "vsrun.planning.fuzzy",
    "evaluate": "vsrun.vision.features",
    "get_feature_set": "vsrun.vision.features",
    "FEATURE_SET_NAMES": "vsrun.vision.features",
    "load_robot": "vsrun.robot.model",
    "RobotModel": "vsrun.robot.model",
    "CameraRobot": "vsrun.robot.camera_robot",
    "compose_spec": "vsrun.app.config",
}

__all__ = [
    "__version__",
    "VsrunError",
    "FeatureError",
    "ModelError",
    "ConfigError",
    "PlannerError",
    "EpisodeError",
    *_LAZY,
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vsrun' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
