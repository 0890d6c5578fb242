"""Seeded random straight obstacle passes for the controller tests (a minimal stand-in for the campaign):
a 4–10 cm sphere at 0.1–1.0 m/s whose closest approach misses a random point of a random robot capsule by
0–4 cm (surface to surface) at a random time, along the configuration an obstacle-free dry run of the same
episode has then; the sphere comes from 0.6–1.2 m away and goes on as far after the pass (it leaves).

``python tests/passes.py N [controller ...]`` prints one line per pass and controller.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, replace

import numpy as np

import vsrun
from vsrun.episode.loop import build_robot
from vsrun.safety.distance import pair_distances
from vsrun.sim.obstacles import ObstacleSpec


@dataclass(frozen=True)
class Pass:
    seed: int
    capsule: int
    t_pass: float
    speed: float
    radius: float
    gap: float
    obstacle: ObstacleSpec


def draw_passes(spec, n: int, seed: int = 0) -> list[Pass]:
    """``n`` passes against ``spec`` (its obstacles replaced), reproducible from ``seed``."""
    dry = vsrun.run_episode(spec.with_(scene=replace(spec.scene, obstacles=[])))
    ts = dry.timeseries.trimmed()
    robot = build_robot(spec)
    radii = robot.capsule_radii
    passes = []
    draw = 0
    while len(passes) < n:
        rng = np.random.default_rng([seed, draw])
        draw += 1
        t_pass = float(rng.uniform(1.0, 0.6 * spec.duration_s))
        row = min(int(np.searchsorted(ts.t, t_pass)), ts.n - 1)
        ends = ts.capsules[row]
        length = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
        area = 2 * np.pi * radii * length + 4 * np.pi * radii ** 2  # exposed surface of each capsule
        k = int(rng.choice(len(radii), p=area / area.sum()))
        axis_point = ends[k, 0] + rng.uniform() * (ends[k, 1] - ends[k, 0])
        axis = (ends[k, 1] - ends[k, 0]) / max(length[k], 1e-9)
        normal = np.cross(axis, rng.normal(size=3))
        normal /= np.linalg.norm(normal)  # approach side: any direction around the link
        radius, speed, gap = rng.uniform(0.04, 0.10), rng.uniform(0.1, 1.0), rng.uniform(0.0, 0.04)
        closest = axis_point + normal * (radius + radii[k] + gap)
        u = np.cross(normal, rng.normal(size=3))
        u /= np.linalg.norm(u)  # path direction, perpendicular to the normal: closest approach at t_pass
        reach = rng.uniform(0.6, 1.2)
        t0 = max(t_pass - reach / speed, 0.0)
        t1 = t_pass + reach / speed
        waypoints = [[t0, *(closest - u * speed * (t_pass - t0))], [t1, *(closest + u * speed * (t1 - t_pass))]]
        obstacle = ObstacleSpec(radius=radius, waypoints=waypoints)
        # keep passes whose aimed point is the closest approach to the whole (dry-run) arm: the path must
        # not cut through another link on its way
        path = np.array([obstacle.position(t) for t in ts.t])
        clearance = min(float(pair_distances(ts.capsules[j], radii, path[j: j + 1], np.array([radius])).surface.min())
                        for j in range(ts.n))
        if clearance < gap - 1e-3:
            continue
        passes.append(Pass(seed=draw - 1, capsule=k, t_pass=t_pass, speed=speed, radius=radius, gap=gap,
                           obstacle=obstacle))
    return passes


def run_pass(spec, p: Pass, controller_params) -> dict:
    """The metrics of ``spec`` with the pass's obstacle and the given controller."""
    s = spec.with_(scene=replace(spec.scene, obstacles=[p.obstacle]), controller=controller_params)
    return vsrun.run_episode(s).metrics


def main(argv: list[str]) -> None:
    n = int(argv[0]) if argv else 12
    names = argv[1:] or ["paper", "qp", "evade"]
    base = vsrun.compose_spec("case1", [])
    params = {name: vsrun.compose_spec("case1", [f"controller={name}"]).controller for name in names}
    for p in draw_passes(base, n):
        for name in names:
            m = run_pass(base, p, params[name])
            print(f"{p.seed:3d} cap{p.capsule} v={p.speed:.2f} r={p.radius:.3f} gap={p.gap:.3f} t={p.t_pass:4.1f} "
                  f"{name:8s} {m['status']:13s} dmin={m['min_distance_m']:.4f} rho2_violated={m['safety_violated']} "
                  f"env={m['environment_contact']} infeasible={m['qp_infeasible_steps']}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
