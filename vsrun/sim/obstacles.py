"""Moving spherical obstacles: piecewise-linear waypoint trajectories (held before the first waypoint and
after the last), moved kinematically in the MuJoCo world (mocap bodies, they never push the robot).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vsrun.errors import ConfigError

__all__ = ["ObstacleSpec", "obstacles_from_config"]


@dataclass(frozen=True)
class ObstacleSpec:
    """A sphere of ``radius`` (m) whose centre follows ``waypoints`` rows ``[t, x, y, z]`` (s, m, world)."""

    radius: float
    waypoints: np.ndarray  # (K, 4)
    key: str = field(default="obstacle", compare=False, repr=False)  # config path, for error messages

    def __post_init__(self) -> None:
        try:
            radius = float(self.radius)
        except (TypeError, ValueError):
            raise ConfigError(f"{self.key}.radius: must be a number, got {self.radius!r}") from None
        if not np.isfinite(radius) or radius <= 0.0:
            raise ConfigError(f"{self.key}.radius: must be positive, got {self.radius!r}")
        try:
            rows = list(self.waypoints)
        except TypeError:
            raise ConfigError(f"{self.key}.waypoints: must be a list of [t, x, y, z] rows") from None
        if not rows:
            raise ConfigError(f"{self.key}.waypoints: at least one waypoint [t, x, y, z] is needed")
        table = np.empty((len(rows), 4))
        for i, row in enumerate(rows):
            where = f"{self.key}.waypoints[{i}]"
            try:
                values = np.asarray(row, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"{where}: must be 4 numbers [t, x, y, z], got {row!r}") from None
            if values.shape != (4,):
                raise ConfigError(f"{where}: must be 4 numbers [t, x, y, z], got {values.size}")
            if not np.all(np.isfinite(values)):
                raise ConfigError(f"{where}: values must be finite, got {row!r}")
            if i > 0 and values[0] <= table[i - 1, 0]:
                raise ConfigError(f"{where}: times must increase ({values[0]} after {table[i - 1, 0]})")
            table[i] = values
        table.setflags(write=False)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "waypoints", table)

    def position(self, t: float) -> np.ndarray:
        """(3,) centre at time ``t``."""
        w = self.waypoints
        return np.array([np.interp(t, w[:, 0], w[:, j]) for j in (1, 2, 3)])

    def velocity(self, t: float) -> np.ndarray:
        """(3,) centre velocity at ``t``: the slope of the segment [t_i, t_i+1) holding t, 0 when held."""
        w = self.waypoints
        i = int(np.searchsorted(w[:, 0], t, side="right")) - 1
        if i < 0 or i >= len(w) - 1:
            return np.zeros(3)
        return (w[i + 1, 1:] - w[i, 1:]) / (w[i + 1, 0] - w[i, 0])


def obstacles_from_config(items: Sequence[Mapping[str, Any]] | None,
                          key: str = "scenario.obstacles") -> list[ObstacleSpec]:
    """Obstacles from a list of ``{radius, waypoints}`` mappings (the scenario YAML)."""
    if items is None:
        return []
    obstacles = []
    for i, item in enumerate(items):
        where = f"{key}[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"{where}: must be a mapping with keys radius, waypoints")
        unknown = set(item) - {"radius", "waypoints"}
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}")
        for name in ("radius", "waypoints"):
            if name not in item:
                raise ConfigError(f"{where}.{name}: missing")
        obstacles.append(ObstacleSpec(radius=item["radius"], waypoints=item["waypoints"], key=where))
    return obstacles
