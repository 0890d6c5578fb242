"""Seeded random obstacle passes for the safety campaign: pure geometry on an obstacle-free dry run.

A pass threatens a point of the robot's body as the robot really is at the pass time (the dry run's
capsules at that control step, not q_des). The point is drawn uniformly over the *exposed* capsule
surface (points inside another capsule or inside the table are redrawn), so a link is chosen in
proportion to the surface an obstacle can reach. With S that surface point, F its foot on the capsule
axis (an end point on the caps) and n = (S − F)/R the outward normal, the obstacle centre at its
closest approach is C = F + (r + R + gap) n and it travels along a unit d ⊥ n. Every point of the
segment lies in the half space n·(x − F) ≤ 0 while the path lies in n·(x − F) = r + R + gap, so the
closest approach of the centre to the axis is exactly r + R + gap, at C, at the planned time (checked
by :func:`check_pass`). gap < 0 down to −(r + R) means the path cuts into the link (aimed at its axis).
The obstacle comes from far away and goes on far away (``extent_m`` each side), so it leaves the
workspace instead of parking next to the robot.

Each pass draws from its own generator ``np.random.default_rng([seed, index])``: a pass does not depend
on how many others there are, nor on the order or the worker that runs it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun.campaign.arms import ArmPass, arm_dry_min_distance, draw_arm
from vsrun.campaign.geometry import in_table, orthonormal, segment_distances, surface_point, unit
from vsrun.errors import ConfigError, EpisodeError
from vsrun.sim.obstacles import HumanArmSpec, ObstacleSpec

__all__ = ["GeneratorParams", "DryRun", "ObstaclePass", "Pass", "generate_passes", "draw_pass", "check_pass",
           "segment_distances", "passes_frame"]

CAMERA_CAPSULE = "camera_body"
_ARM_COLUMNS = tuple(ArmPass(aim="", capsule_name="", link=0, peak_speed=1.0, gap=0.0, t_goal=0.0,
                             shoulder=np.zeros(3), rest=np.zeros(3), goal=np.zeros(3), hold=0.0).row())
_MAX_DRAWS = 200  # redraws of a pass whose geometry is rejected (hidden surface point, obstacle in the table)


@dataclass
class GeneratorParams:
    """The ranges a pass is drawn from (the ``generator`` node of ``conf/campaign/``)."""

    speed_mps: tuple[float, float] = (0.1, 1.0)
    radius_m: tuple[float, float] = (0.04, 0.10)
    gap_max_m: float = 0.45  # the surface gap is uniform in [−(r + R), gap_max]: aimed .. well beyond ρ1
    during_share: float = 0.5  # share of passes timed during the convergence, the others after it
    earliest_s: float = 0.3
    after_window_s: float = 4.0  # passes after the convergence fall within this window after it
    start_clearance_m: float = 0.4  # the obstacle is at least this far along its path from C at t = 0 ...
    start_distance_m: float = 0.3  # ... and at least this far from every capsule (surface to surface)
    two_obstacle_share: float = 0.15
    second_offset_s: tuple[float, float] = (-1.0, 1.0)  # closest-approach time of the second obstacle
    camera_share: float = 0.1  # share of passes aimed at the camera body
    occlusion_share: float = 0.0  # share of passes crossing the camera-target line of sight (occluding the view)
    extent_m: float = 3.0  # path length before and after the closest approach
    leave_distance_m: float = 0.5  # the episode lasts until the obstacle is this far past C ...
    resume_window_s: float = 3.0  # ... plus this, to measure the resumption of the task
    max_duration_s: float = 14.0
    arm_share: float = 0.25  # share of passes that are a human arm's reach (vsrun.campaign.arms)
    arm_target_share: float = 0.5  # of those, reaches for the target on the table (the others: for the body)
    arm_speed_mps: tuple[float, float] = (0.5, 2.0)  # peak wrist speed of the minimum-jerk reach

    def __post_init__(self) -> None:
        for key in ("speed_mps", "radius_m", "second_offset_s", "arm_speed_mps"):
            if len(getattr(self, key)) != 2:
                raise ConfigError(f"campaign.generator.{key}: needs [low, high], got {list(getattr(self, key))}")
            lo, hi = getattr(self, key)
            if not lo <= hi:
                raise ConfigError(f"campaign.generator.{key}: needs [low, high] with low <= high, got {[lo, hi]}")
        if not self.speed_mps[0] > 0.0 or not self.radius_m[0] > 0.0:
            raise ConfigError("campaign.generator.speed_mps/radius_m: must be positive")
        if not (self.arm_speed_mps[0] > 0.0 and self.arm_speed_mps[1] <= 2.0):
            raise ConfigError("campaign.generator.arm_speed_mps: must be within (0, 2] m/s")
        for key in ("during_share", "two_obstacle_share", "camera_share", "occlusion_share", "arm_share",
                    "arm_target_share"):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ConfigError(f"campaign.generator.{key}: must be in [0, 1], got {getattr(self, key)}")
        if self.arm_share + self.occlusion_share > 1.0:  # disjoint shares of the passes (draw_pass)
            raise ConfigError("campaign.generator.arm_share + occlusion_share: must be at most 1, got "
                              f"{self.arm_share + self.occlusion_share:g}")
        for key in ("gap_max_m", "earliest_s", "after_window_s", "start_clearance_m", "start_distance_m", "extent_m",
                    "leave_distance_m", "resume_window_s", "max_duration_s"):
            if not getattr(self, key) >= 0.0:
                raise ConfigError(f"campaign.generator.{key}: must be >= 0, got {getattr(self, key)}")
        if not self.extent_m > self.leave_distance_m:
            raise ConfigError("campaign.generator.extent_m: must exceed leave_distance_m")


@dataclass(frozen=True, slots=True)
class DryRun:
    """The robot's motion in the obstacle-free run of the campaign's episode."""

    t: np.ndarray  # (T,) s, control steps
    capsules: np.ndarray  # (T, K, 2, 3) world end points
    capsule_radii: np.ndarray  # (K,)
    capsule_names: tuple[str, ...]
    capsule_links: tuple[int, ...]  # 1..nq arm links, nq + 1 camera body
    convergence_time_s: float
    table: tuple[np.ndarray, np.ndarray] | None = None  # (centre (3,), half sizes (3,)) of the table box
    sight: np.ndarray | None = None  # (T, 2, 3) camera position and target centre (world): the line of sight
    target: np.ndarray | None = None  # (3,) the target's centre (what an arm reaches for)


@dataclass(frozen=True, slots=True)
class ObstaclePass:
    """One obstacle's straight pass: centre C at ``t_close``, moving along ``direction`` at ``speed``."""

    capsule: int
    capsule_name: str
    link: int
    radius: float
    speed: float
    gap: float  # planned surface gap to the threatened capsule at C (negative: cuts into it)
    t_close: float
    closest: np.ndarray  # (3,) C
    normal: np.ndarray  # (3,) n, from the capsule axis towards C
    direction: np.ndarray  # (3,) d ⊥ n
    extent: float

    def spec(self, key: str = "obstacle") -> ObstacleSpec:
        span = self.extent / self.speed
        d = self.extent * self.direction
        waypoints = [[self.t_close - span, *(self.closest - d)], [self.t_close, *self.closest],
                     [self.t_close + span, *(self.closest + d)]]
        return ObstacleSpec(radius=self.radius, waypoints=waypoints, key=key)


@dataclass(frozen=True, slots=True)
class Pass:
    index: int
    phase: str  # "during" or "after" the dry run's convergence
    duration_s: float
    obstacles: tuple[ObstaclePass, ...]
    dry_min_distance_m: float  # surface distance the pass would reach if the robot ignored it
    occluding: bool = False  # the first obstacle crosses the camera-target line of sight
    arm: ArmPass | None = None  # an arm's reach (then no sphere)

    def obstacle_specs(self) -> list[ObstacleSpec]:
        return [o.spec(f"pass {self.index} obstacle {i}") for i, o in enumerate(self.obstacles)]

    def arm_specs(self) -> list[HumanArmSpec]:
        return [self.arm.spec(f"pass {self.index} arm")] if self.arm is not None else []

    def row(self) -> dict:
        """Flat, JSON-ready parameters (obstacle j's columns are ``o<j>_*``; absent ones are None)."""
        row: dict = {"pass": self.index, "phase": self.phase, "pass_duration_s": self.duration_s,
                     "n_obstacles": len(self.obstacles), "dry_min_distance_m": self.dry_min_distance_m,
                     "occluding": self.occluding}
        for j in (1, 2):
            o = self.obstacles[j - 1] if j <= len(self.obstacles) else None
            p = f"o{j}_"
            row[p + "capsule"] = o.capsule_name if o else None
            row[p + "link"] = o.link if o else None
            for key in ("radius", "speed", "gap", "t_close"):
                unit = {"radius": "_m", "speed": "_mps", "gap": "_m", "t_close": "_s"}[key]
                row[p + key + unit] = float(getattr(o, key)) if o else None
            for name, vec in (("", "closest"), ("n", "normal"), ("d", "direction")):
                for a, axis in enumerate("xyz"):
                    row[f"{p}{name}{axis}"] = float(getattr(o, vec)[a]) if o else None
        arm = self.arm.row() if self.arm is not None else dict.fromkeys(_ARM_COLUMNS)
        return {**row, **arm}


def _draw_obstacle(rng: np.random.Generator, dry: DryRun, g: GeneratorParams, t_close: float,
                   camera: bool) -> ObstaclePass:
    radius = rng.uniform(*g.radius_m)
    speed = rng.uniform(*g.speed_mps)
    t_close = max(t_close, g.earliest_s, g.start_clearance_m / speed)
    k = min(int(np.searchsorted(dry.t, t_close - 1e-9)), len(dry.t) - 1)  # the first step at or after it
    t_close = float(dry.t[k])  # a logged control step: its configuration is the dry run's exactly
    ends, radii = dry.capsules[k], dry.capsule_radii
    cam = dry.capsule_names.index(CAMERA_CAPSULE) if camera else -1
    lengths = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    area = 2.0 * np.pi * radii * lengths + 4.0 * np.pi * radii**2
    for _ in range(_MAX_DRAWS):
        c = cam if camera else int(rng.choice(len(radii), p=area / area.sum()))
        R = float(radii[c])
        foot, n = surface_point(rng, ends[c], R)
        S = foot + R * n
        others = np.delete(np.arange(len(radii)), c)
        # the camera body sits inside the flange capsule: aimed at, it is never "exposed"
        hidden = not camera and bool(np.any(segment_distances(S, ends[others]) < radii[others]))
        gap = rng.uniform(-(radius + R), g.gap_max_m)
        C = foot + (radius + R + gap) * n
        u, w = orthonormal(n)
        phi = rng.uniform(0.0, 2.0 * np.pi)
        d = np.cos(phi) * u + np.sin(phi) * w
        if hidden or in_table(S, dry.table, 0.0) or C[2] < radius or in_table(C, dry.table, radius):
            continue
        # where it is at t = 0: clear of the whole robot as it starts (not only of the threatened link)
        start = C - d * speed * t_close
        if np.min(segment_distances(start, dry.capsules[0]) - radii) - radius < g.start_distance_m:
            continue
        return ObstaclePass(capsule=c, capsule_name=dry.capsule_names[c], link=int(dry.capsule_links[c]),
                            radius=float(radius), speed=float(speed), gap=float(gap), t_close=t_close,
                            closest=C, normal=n, direction=d, extent=g.extent_m)
    raise EpisodeError(f"campaign: no admissible pass geometry in {_MAX_DRAWS} draws (robot inside the table?)")


def _draw_occluding(rng: np.random.Generator, dry: DryRun, g: GeneratorParams, t_close: float) -> ObstaclePass:
    """A pass whose centre crosses the line of sight at ``t_close``, 45-80 % of the way from the camera to the
    target, moving across it; its threatened capsule is the one nearest that point."""
    radius = rng.uniform(*g.radius_m)
    speed = rng.uniform(*g.speed_mps)
    t_close = max(t_close, g.earliest_s, g.start_clearance_m / speed)
    k = min(int(np.searchsorted(dry.t, t_close - 1e-9)), len(dry.t) - 1)
    t_close = float(dry.t[k])
    ends, radii = dry.capsules[k], dry.capsule_radii
    camera, target = dry.sight[k]
    axis = unit(target - camera)
    for _ in range(_MAX_DRAWS):
        C = camera + rng.uniform(0.45, 0.8) * (target - camera)
        if C[2] < radius or in_table(C, dry.table, radius):
            continue
        surface = segment_distances(C, ends) - radii
        c = int(np.argmin(surface))
        a, b = ends[c]
        u = float(np.clip((C - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0))
        n = unit(C - (a + u * (b - a)))
        across = np.cross(axis, n)
        if np.linalg.norm(across) < 1e-6:  # the line of sight along the normal: any direction across it
            across = orthonormal(n)[0]
        d = unit(across) * (1.0 if rng.random() < 0.5 else -1.0)
        start = C - d * speed * t_close
        if np.min(segment_distances(start, dry.capsules[0]) - radii) - radius < g.start_distance_m:
            continue
        return ObstaclePass(capsule=c, capsule_name=dry.capsule_names[c], link=int(dry.capsule_links[c]),
                            radius=float(radius), speed=float(speed), gap=float(surface[c] - radius),
                            t_close=t_close, closest=C, normal=n, direction=d, extent=g.extent_m)
    raise EpisodeError(f"campaign: no admissible occluding pass in {_MAX_DRAWS} draws")


def check_pass(p: Pass, dry: DryRun, tol: float = 1e-6) -> None:
    """The generator's own check: at t_close, each centre is r + R + gap from its capsule's axis (dry run)."""
    for o in p.obstacles:
        k = int(np.searchsorted(dry.t, o.t_close - 1e-9))
        d = float(segment_distances(o.spec().position(o.t_close), dry.capsules[k, o.capsule][None])[0])
        want = o.radius + float(dry.capsule_radii[o.capsule]) + o.gap
        if abs(d - want) > tol:
            raise EpisodeError(f"campaign: pass {p.index}: closest approach {d:.6f} m, planned {want:.6f} m")


def _dry_min_distance(obstacles: tuple[ObstaclePass, ...], dry: DryRun) -> float:
    best = np.inf
    for o in obstacles:
        spec = o.spec()
        centres = np.column_stack([np.interp(dry.t, spec.waypoints[:, 0], spec.waypoints[:, j]) for j in (1, 2, 3)])
        surface = segment_distances(centres, dry.capsules) - dry.capsule_radii - o.radius
        best = min(best, float(surface.min()))
    return best


def draw_pass(seed: int, index: int, dry: DryRun, g: GeneratorParams) -> Pass:
    """Pass ``index`` of the campaign seeded ``seed`` (its own generator: independent of the others)."""
    rng = np.random.default_rng([seed, index])
    t_conv = dry.convergence_time_s
    # the pass's kind from one uniform u of a stream of its own, on disjoint intervals: an arm's reach for
    # u < arm_share, an occluding sphere pass for the next occlusion_share, a plain sphere pass above. Each share
    # is then exactly that share of all passes, either at 0 leaves the other kind's passes as drawn alone, and
    # the sphere passes (stream ``rng``) keep their geometry whatever the shares
    arm_rng = np.random.default_rng([seed, index, 1])  # the arm's reach continues this stream
    u = arm_rng.random()
    arm_share = g.arm_share if dry.target is not None else 0.0
    if u < arm_share:
        during = arm_rng.random() < g.during_share
        t_goal = arm_rng.uniform(g.earliest_s, max(t_conv, g.earliest_s)) if during else arm_rng.uniform(
            t_conv, t_conv + g.after_window_s)
        arm = draw_arm(arm_rng, dry, g, t_goal, dry.target)
        spec = arm.spec()
        end = spec.t_end + g.resume_window_s
        duration = min(g.max_duration_s, float(dry.t[-1]) + float(dry.t[1] - dry.t[0]), end)
        return Pass(index=index, phase="during" if arm.t_goal < t_conv else "after", duration_s=round(duration, 2),
                    obstacles=(), dry_min_distance_m=arm_dry_min_distance(spec, dry), arm=arm)
    during = rng.random() < g.during_share
    t1 = rng.uniform(g.earliest_s, max(t_conv, g.earliest_s)) if during else rng.uniform(
        t_conv, t_conv + g.after_window_s)
    first = _draw_obstacle(rng, dry, g, t1, camera=rng.random() < g.camera_share)
    occluding = dry.sight is not None and u < arm_share + g.occlusion_share
    if occluding:
        first = _draw_occluding(np.random.default_rng([seed, index, 2]), dry, g, first.t_close)
    obstacles = [first]
    if rng.random() < g.two_obstacle_share:
        obstacles.append(_draw_obstacle(rng, dry, g, first.t_close + rng.uniform(*g.second_offset_s), camera=False))
    end = max(o.t_close + g.leave_distance_m / o.speed for o in obstacles) + g.resume_window_s
    duration = min(g.max_duration_s, float(dry.t[-1]) + float(dry.t[1] - dry.t[0]), end)
    p = Pass(index=index, phase="during" if first.t_close < t_conv else "after", duration_s=round(duration, 2),
             obstacles=tuple(obstacles), dry_min_distance_m=_dry_min_distance(tuple(obstacles), dry),
             occluding=occluding)
    check_pass(p, dry)
    return p


def generate_passes(n: int, seed: int, dry: DryRun, g: GeneratorParams) -> list[Pass]:
    if n < 1:
        raise ConfigError(f"campaign.n: needs at least one pass, got {n}")
    return [draw_pass(seed, i, dry, g) for i in range(n)]


def passes_frame(passes: list[Pass]):
    """The pass parameters as a DataFrame, one row per pass (``passes.parquet``)."""
    import pandas as pd

    return pd.DataFrame([p.row() for p in passes])
