"""Arm reaches for the safety campaign: a person's arm (vsrun.sim.obstacles.HumanArmSpec) reaching, on a
minimum-jerk path, either for a point of the robot's body or for the target on the table (the object the
camera looks at), and back. Pure geometry on the dry run, like :mod:`vsrun.campaign.passes`.

A reach aimed at the body picks a point S of the exposed capsule surface at the wrist's arrival time (as
the sphere passes do), with its outward normal n; the hand's tip is to arrive at S + (r_hand + gap) n along
an approach direction u (u·n < 0, within 60° of −n). A reach for the target puts the tip ``gap`` above the
target's centre, approached from a random side away from the robot's base, 10–50° downwards. The wrist goal
is the tip moved back by the hand's length along u, the shoulder 70–95 % of the arm's reach behind the
wrist (along u, tilted up to 25°), the rest pose the wrist hanging 0.4 m below the shoulder. The elbow
points sideways and down from the reach (to its right, 55° below the horizontal): a hint straight down
lies along the hanging arm, and the elbow would turn over as the wrist swings forward under the shoulder.
The elbow then follows from the arm's own solution, so the planned gap is approximate: the pass records the distance the
dry run's configurations reach (``dry_min_distance_m``), from the arm's real motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun.campaign.geometry import in_table, segment_distances, surface_point, unit
from vsrun.errors import ConfigError
from vsrun.sim.obstacles import HumanArmSpec

__all__ = ["ArmPass", "draw_arm", "arm_dry_min_distance"]

_MAX_DRAWS = 500


@dataclass(frozen=True, slots=True)
class ArmPass:
    """One arm reach: aimed at the ``body`` (capsule ``capsule_name``) or the ``target``."""

    aim: str
    capsule_name: str  # the threatened capsule, "" for the target
    link: int  # its link, -1 for the target
    peak_speed: float
    gap: float  # planned tip gap (m)
    t_goal: float  # the wrist arrives at its goal
    shoulder: np.ndarray
    rest: np.ndarray
    goal: np.ndarray
    hold: float

    def spec(self, key: str = "arm") -> HumanArmSpec:
        reach = 1.875 * float(np.linalg.norm(self.goal - self.rest)) / self.peak_speed
        u = unit(np.r_[(self.goal - self.rest)[:2], 0.0] + 1e-9)  # the reach's horizontal direction
        return HumanArmSpec(shoulder=self.shoulder, rest=self.rest, goal=self.goal, t_start=self.t_goal - reach,
                            peak_speed_mps=self.peak_speed, hold_s=self.hold, key=key,
                            elbow_hint=np.array([0.7 * u[1], -0.7 * u[0], -1.0]))

    def row(self) -> dict:
        row = {"arm_aim": self.aim, "arm_capsule": self.capsule_name or None, "arm_link": self.link,
               "arm_peak_speed_mps": self.peak_speed, "arm_gap_m": self.gap, "arm_t_goal_s": self.t_goal,
               "arm_hold_s": self.hold}
        for name in ("shoulder", "rest", "goal"):
            for a, axis in enumerate("xyz"):
                row[f"arm_{name}_{axis}"] = float(getattr(self, name)[a])
        return row


def _tilt(rng: np.random.Generator, u: np.ndarray, max_deg: float) -> np.ndarray:
    """``u`` turned by a random angle up to ``max_deg`` about a random perpendicular axis."""
    axis = unit(np.cross(u, rng.normal(size=3)))
    a = np.radians(rng.uniform(0.0, max_deg))
    return np.cos(a) * u + np.sin(a) * np.cross(axis, u)


def arm_dry_min_distance(spec: HumanArmSpec, dry) -> float:
    """The smallest surface distance between the arm and the robot over the dry run's configurations."""
    best = np.inf
    u = np.linspace(0.0, 1.0, 25)[:, None]
    for k in range(0, len(dry.t), 2):
        for (a, b), r in zip(spec.segments(float(dry.t[k])), spec.radii, strict=True):
            d = segment_distances(a + u * (b - a), dry.capsules[k]) - dry.capsule_radii - r
            best = min(best, float(d.min()))
    return best


def draw_arm(rng: np.random.Generator, dry, g, t_goal: float, target: np.ndarray) -> ArmPass:
    """One arm reach (``g``: the generator's ``arm_*`` ranges) arriving at ``t_goal`` or later."""
    fields = HumanArmSpec.__dataclass_fields__
    lengths, radii = fields["lengths"].default, fields["radii"].default
    reach_max = lengths[0] + lengths[1]
    at_target = rng.random() < g.arm_target_share
    for _ in range(_MAX_DRAWS):
        speed = float(rng.uniform(*g.arm_speed_mps))
        hold = float(rng.uniform(0.2, 1.0))
        k = min(int(np.searchsorted(dry.t, max(t_goal, g.earliest_s) - 1e-9)), len(dry.t) - 1)
        ends, R = dry.capsules[k], dry.capsule_radii
        gap = float(rng.uniform(0.0, 0.1) if at_target else rng.uniform(-(radii[2] + 0.03), g.gap_max_m))
        if at_target:
            c, name, link = -1, "", -1
            phi = rng.uniform(0.0, 2.0 * np.pi)
            down = np.radians(rng.uniform(10.0, 50.0))
            u = np.array([np.cos(phi) * np.cos(down), np.sin(phi) * np.cos(down), -np.sin(down)])
            tip = target + np.array([0.0, 0.0, radii[2] + gap])
        else:
            lens = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
            area = 2.0 * np.pi * R * lens + 4.0 * np.pi * R**2
            c = int(rng.choice(len(R), p=area / area.sum()))
            foot, n = surface_point(rng, ends[c], float(R[c]))
            S = foot + R[c] * n
            others = np.delete(np.arange(len(R)), c)
            if np.any(segment_distances(S, ends[others]) < R[others]) or in_table(S, dry.table, 0.0):
                continue
            name, link = dry.capsule_names[c], int(dry.capsule_links[c])
            u = _tilt(rng, -n, 60.0)
            tip = S + (radii[2] + gap) * n
        wrist = tip - lengths[2] * u
        shoulder = wrist - rng.uniform(0.7, 0.95) * reach_max * _tilt(rng, u, 25.0)
        rest = shoulder + np.array([0.0, 0.0, -0.4]) - 0.1 * unit(np.r_[u[:2], 0.0] + 1e-9)
        if at_target and np.linalg.norm(shoulder[:2]) < np.linalg.norm(target[:2]) + 0.1:
            continue  # the person stands beyond the target, not on the robot's side
        if shoulder[2] < 0.4 or rest[2] < 0.1 or any(in_table(p, dry.table, 0.1) for p in (shoulder, rest)):
            continue
        try:
            arm = ArmPass(aim="target" if at_target else "body", capsule_name=name, link=link, peak_speed=speed,
                          gap=gap, t_goal=float(dry.t[k]), shoulder=shoulder, rest=rest, goal=wrist, hold=hold)
            spec = arm.spec()
        except ConfigError:  # the path leaves the arm's reach: draw again
            continue
        if spec.t_start < g.earliest_s:  # too early for a reach this long: aim at a later configuration
            t_goal = g.earliest_s + spec.reach_s
            continue
        # at rest, clear of the robot all along the dry run until the reach starts
        until = max(1, int(np.searchsorted(dry.t, spec.t_start)))
        u_s = np.linspace(0.0, 1.0, 9)[:, None]
        points = [(a + u_s * (b - a), r) for (a, b), r in zip(spec.segments(0.0), spec.radii, strict=True)]
        clear = min(float((segment_distances(p, dry.capsules[j]) - dry.capsule_radii - r).min())
                    for j in range(0, until, 10) for p, r in points)
        if clear < g.start_distance_m:
            continue
        return arm
    raise ConfigError(f"campaign: no admissible arm reach in {_MAX_DRAWS} draws")
