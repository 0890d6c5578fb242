"""The arms of conf/robot/ (every file but the free camera's): the robot-parametrised tests run each of them,
so a robot added as one model file and one config file goes through every check (docs/robots.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from vsrun.robot.model import DEFAULT_MJCF, RobotModel, load_robot

CONF = Path(__file__).resolve().parents[1] / "conf"
CONFIGS = {p.stem: yaml.safe_load(p.read_text()) for p in sorted((CONF / "robot").glob("*.yaml"))}
ARMS = [name for name, c in CONFIGS.items() if c["name"] != "camera"]
OFFSET = tuple(yaml.safe_load((CONF / "camera" / "default.yaml").read_text())["offset"])


def model_path(name: str) -> Path:
    """The arm's MJCF, a shipped asset."""
    return DEFAULT_MJCF.parent / Path(CONFIGS[name]["model"]).name


def arm(name: str, offset=OFFSET) -> RobotModel:
    return load_robot(offset, model_path(name))


arms = pytest.mark.parametrize("name", ARMS)
