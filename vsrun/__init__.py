"""vsrun: image-moment visual servoing with safe interaction (Sadeghian, Villani et al.).

The flat public API lives here; subpackages are named after the architecture:
``vision`` (camera, moments, features), ``robot`` (Pinocchio kinematics), ``sim`` (MuJoCo world),
``safety`` (proximity, repulsion), ``control`` (eq. 24 and baselines), ``planning`` (desired
variance), ``runner`` (episodes, metrics, recordings, sweeps).
"""

from __future__ import annotations

import logging
from importlib.metadata import PackageNotFoundError, version

from vsrun.errors import (
    ConfigError,
    EpisodeError,
    FeatureError,
    ModelError,
    PlannerError,
    VsrunError,
)

# PyOpenGL (imported by MuJoCo for EGL rendering) logs at INFO that an optional accelerator is missing;
# under Hydra's job logging that line would land in every run's output.
logging.getLogger("OpenGL").setLevel(logging.WARNING)

try:
    __version__ = version("vsrun")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "VsrunError",
    "FeatureError",
    "ModelError",
    "ConfigError",
    "PlannerError",
    "EpisodeError",
]
