"""Moving obstacles: spheres on piecewise-linear waypoint trajectories (held before the first waypoint and
after the last), and human arms (three capsules from a shoulder) in minimum-jerk reaches; both moved
kinematically in the MuJoCo world (mocap bodies, they never push the robot).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vsrun.errors import ConfigError

__all__ = ["ObstacleSpec", "minimum_jerk", "ARM_PARTS", "ELBOW_HINT_MIN_DEG", "HumanArmSpec"]


@dataclass(frozen=True)
class ObstacleSpec:
    """A sphere of ``radius`` (m) whose centre follows ``waypoints`` rows ``[t, x, y, z]`` (s, m, world)."""

    radius: float
    # (K, 4); typed loosely in the config because OmegaConf rejects ints (``[0, 0.6, ...]``) in nested float lists
    waypoints: np.ndarray = field(metadata={"config_type": list[Any]})
    key: str = field(default="obstacle", compare=False, repr=False, metadata={"config": "key"})  # for messages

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


def minimum_jerk(tau: float) -> tuple[float, float]:
    """Flash and Hogan's minimum-jerk profile: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and ds/dτ (τ clamped to [0, 1]).

    A reach of length D in time T then peaks at 1.875 D / T at mid-motion (Flash and Hogan, 1985)."""
    tau = min(max(tau, 0.0), 1.0)
    t2 = tau * tau
    return t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * t2 * (1.0 - tau) * (1.0 - tau)


ARM_PARTS = ("upper_arm", "forearm", "hand")
ELBOW_HINT_MIN_DEG = 15.0


@dataclass(frozen=True)
class HumanArmSpec:
    """A human arm reaching from a fixed ``shoulder``: upper arm, forearm and hand as three capsules.

    The wrist rests at ``rest`` until ``t_start``, reaches ``goal`` on a straight minimum-jerk path whose peak
    speed is ``peak_speed_mps`` (the duration follows: T = 1.875 D / v_peak), holds there ``hold_s`` and comes
    back the same way. The elbow solves the two-link arm in the plane that holds the shoulder, the wrist and
    ``elbow_hint`` (the elbow falls towards it, as under gravity); the hand continues the forearm. The hint
    must stay at least ``ELBOW_HINT_MIN_DEG`` off the shoulder–wrist line along the whole path: where the line
    swings through the hint, that plane turns over and the elbow with it, a jump no arm makes.
    """

    shoulder: np.ndarray = field(metadata={"config_type": list[float]})
    rest: np.ndarray = field(metadata={"config_type": list[float]})
    goal: np.ndarray = field(metadata={"config_type": list[float]})
    t_start: float
    peak_speed_mps: float = 1.0
    hold_s: float = 0.5
    lengths: tuple[float, float, float] = (0.30, 0.28, 0.18)  # upper arm, forearm, hand (m)
    radii: tuple[float, float, float] = (0.05, 0.04, 0.045)  # m
    elbow_hint: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]),
                                   metadata={"config_type": list[float]})
    key: str = field(default="arm", compare=False, repr=False, metadata={"config": "key"})

    def __post_init__(self) -> None:
        for name in ("shoulder", "rest", "goal", "elbow_hint"):
            try:
                v = np.asarray(getattr(self, name), dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"{self.key}.{name}: must be 3 numbers") from None
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ConfigError(f"{self.key}.{name}: must be 3 finite numbers, got {getattr(self, name)!r}")
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        for name in ("lengths", "radii"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3 or not all(np.isfinite(x) and x > 0.0 for x in v):
                raise ConfigError(f"{self.key}.{name}: must be 3 positive numbers (upper arm, forearm, hand)")
            object.__setattr__(self, name, v)
        if not 0.0 < float(self.peak_speed_mps) <= 2.0:
            raise ConfigError(f"{self.key}.peak_speed_mps: must be in (0, 2], got {self.peak_speed_mps!r}")
        if not float(self.hold_s) >= 0.0 or not np.isfinite(float(self.t_start)):
            raise ConfigError(f"{self.key}: hold_s must be >= 0 and t_start finite")
        if np.linalg.norm(self.goal - self.rest) < 1e-6:
            raise ConfigError(f"{self.key}: goal and rest coincide")
        l1, l2 = self.lengths[:2]
        d = self.reach_distances()
        if d.max() > l1 + l2 + 1e-9 or d.min() < abs(l1 - l2) - 1e-9:
            raise ConfigError(f"{self.key}: the wrist path leaves the arm's reach "
                              f"[{abs(l1 - l2):.3f}, {l1 + l2:.3f}] m from the shoulder "
                              f"(from {d.min():.3f} to {d.max():.3f} m)")
        off = self.hint_clearance_deg()
        if not off >= ELBOW_HINT_MIN_DEG:
            raise ConfigError(f"{self.key}.elbow_hint: comes within {off:.1f}° of the shoulder–wrist line on the "
                              f"path (at least {ELBOW_HINT_MIN_DEG:.0f}°: the elbow would turn over); point it "
                              f"sideways from the reach")

    def hint_clearance_deg(self) -> float:
        """The least angle between ``elbow_hint`` and the shoulder–wrist line over the wrist's straight path."""
        w = self.rest + np.linspace(0.0, 1.0, 65)[:, None] * (self.goal - self.rest)
        e = (w - self.shoulder) / np.linalg.norm(w - self.shoulder, axis=1, keepdims=True)
        hint = self.elbow_hint / np.linalg.norm(self.elbow_hint)
        return float(np.degrees(np.arccos(np.clip(np.abs(e @ hint), 0.0, 1.0))).min())

    def reach_distances(self) -> np.ndarray:
        """Shoulder–wrist distances at both ends of the path and its point nearest the shoulder."""
        ab = self.goal - self.rest
        u = min(max(float((self.shoulder - self.rest) @ ab / (ab @ ab)), 0.0), 1.0)
        points = np.array([self.rest, self.goal, self.rest + u * ab])
        return np.linalg.norm(points - self.shoulder, axis=1)

    @property
    def reach_s(self) -> float:
        """Duration of one reach (out or back)."""
        return 1.875 * float(np.linalg.norm(self.goal - self.rest)) / float(self.peak_speed_mps)

    @property
    def t_goal(self) -> float:
        """When the wrist arrives at the goal."""
        return float(self.t_start) + self.reach_s

    @property
    def t_end(self) -> float:
        """When the wrist is back at rest."""
        return self.t_goal + float(self.hold_s) + self.reach_s

    def wrist(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(3,) wrist position and (3,) velocity at ``t``."""
        T = self.reach_s
        back = float(t) > self.t_goal + float(self.hold_s)
        tau = ((float(t) - self.t_goal - float(self.hold_s)) if back else (float(t) - float(self.t_start))) / T
        s, ds = minimum_jerk(tau)
        a, b = (self.goal, self.rest) if back else (self.rest, self.goal)
        return a + s * (b - a), (ds / T) * (b - a)

    def joints(self, t: float) -> np.ndarray:
        """(4, 3) shoulder, elbow, wrist and hand tip at ``t``."""
        S, (W, _) = self.shoulder, self.wrist(t)
        l1, l2, l3 = self.lengths
        sw = W - S
        d = float(np.linalg.norm(sw))
        e = sw / d
        a = (l1 * l1 - l2 * l2 + d * d) / (2.0 * d)  # elbow's projection on the shoulder–wrist line
        h = np.sqrt(max(l1 * l1 - a * a, 0.0))
        side = self.elbow_hint - (self.elbow_hint @ e) * e
        n = float(np.linalg.norm(side))  # ≥ sin(ELBOW_HINT_MIN_DEG) |hint|: checked on the whole path
        E = S + a * e + (h / n) * side
        fore = (W - E) / l2
        return np.array([S, E, W, W + l3 * fore])

    def segments(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """(3, 2, 3) capsule end points (upper arm, forearm, hand) at ``t``."""
        j = self.joints(t)
        if out is None:
            out = np.empty((3, 2, 3))
        out[:, 0], out[:, 1] = j[:3], j[1:]
        return out
