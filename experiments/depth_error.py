"""The depth pipeline's distance error against the truth, per robot link, over campaign passes.

At every depth frame and for every robot capsule whose true distance to an obstacle is under ``sensing.roi_m``,
the error is the distance to the occupied space the frame gives (sensed) minus the true one at the same
instant (negative: conservative). Also the time series' error, sensed − true at every control step, which adds
the latency and the prediction over it. The passes are the campaign's (``vsrun campaign`` with the same n, seed
and overrides draws the same ones).

    MUJOCO_GL=egl .venv/bin/python experiments/depth_error.py [n_passes [seed [controller]]] [overrides...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform)
from vsrun.app.campaign import compose_campaign, make_plan, split_overrides
from vsrun.campaign.worker import PassTask, episode_of
from vsrun.episode.loop import run_episode


def main(argv: list[str]) -> None:
    numbers = [a for a in argv if "=" not in a]
    n = int(numbers[0]) if numbers else 30
    seed = int(numbers[1]) if len(numbers) > 1 else 3141
    controller = numbers[2] if len(numbers) > 2 else "qp"
    preset, campaign_overrides, episode_overrides = split_overrides([a for a in argv if "=" in a])
    cfg = compose_campaign(preset, campaign_overrides)
    for key, value in (("n", n), ("seed", seed), ("controllers", [controller]), ("sensing", ["oracle", "depth"])):
        cfg[key] = value
    plan = make_plan(cfg, episode_overrides)
    spec = plan.specs[f"{controller}@depth"]
    names = None
    frame_errors: list[np.ndarray] = []  # (frames × capsules) rows per pass, NaN where the truth is beyond reach
    step_errors: list[np.ndarray] = []
    cpu = time.process_time()
    for p in plan.passes:
        result = run_episode(episode_of(spec, PassTask(p.index, p.duration_s, tuple(p.obstacle_specs()),
                                                       tuple(p.arm_specs()))))
        names = result.scene.capsule_names
        frames = result.depth.frames
        sensed, true = np.array([f.sensed for f in frames]), np.array([f.true for f in frames])
        frame_errors.append(np.where(true < spec.sensing.roi_m, sensed - true, np.nan))  # inf: nothing seen
        ts = result.timeseries
        near = ts.distance[: ts.n] < spec.sensing.roi_m
        step_errors.append(ts.sensed_distance[: ts.n][near] - ts.distance[: ts.n][near])
    cpu = (time.process_time() - cpu) / len(plan.passes)
    errors = np.concatenate(frame_errors)
    print(f"{len(plan.passes)} passes, {errors.shape[0]} frames; sensed - true (m) at the frames, per link:")
    print(f"{'link':>12} {'samples':>8} {'unseen':>7} {'median':>8} {'p99':>8} {'max':>8} {'p1':>8}")
    for k, name in enumerate([*names, "all"]):
        e = errors[:, k] if k < len(names) else errors.ravel()
        e = e[~np.isnan(e)]
        unseen = np.isinf(e).mean() if e.size else 0.0
        e = e[np.isfinite(e)]
        if e.size:
            print(f"{name:>12} {e.size:8d} {unseen:7.1%} {np.median(e):8.4f} {np.quantile(e, 0.99):8.4f} "
                  f"{e.max():8.4f} {np.quantile(e, 0.01):8.4f}")
    steps = np.concatenate(step_errors)
    unseen, steps = np.isinf(steps).mean(), steps[np.isfinite(steps)]
    print(f"time series (closest pair, every control step within reach, latency included): {steps.size} steps, "
          f"{unseen:.1%} unseen, median {np.median(steps):.4f}, p99 {np.quantile(steps, 0.99):.4f}, "
          f"max {steps.max():.4f}")
    print(f"CPU time per episode {cpu:.2f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
