"""Rerun single passes of a campaign, one controller each, and print what happened: the outcome and a trace
of the interaction (true distance and link, ν2, the feature error, infeasible steps, active barrier rows).

The passes are the campaign's: ``vsrun campaign --seed S`` with the same overrides draws the same pass i
whatever its ``--n`` (each pass draws from its own generator), so a failing row of ``results.parquet`` is
reproduced here in a fraction of a second of CPU.

    MUJOCO_GL=egl .venv/bin/python experiments/campaign_pass.py SEED PASS[,PASS...] [CONTROLLER[,...]]
        [--every S] [overrides...]

``--every S`` prints the trace every S seconds (0: no trace; default 0.1 s, from the obstacle's approach).
Overrides are those of ``vsrun campaign`` (episode keys, ``campaign.*`` keys, ``sensing=...``).
"""

from __future__ import annotations

import sys

import numpy as np

import vsrun  # noqa: F401  (the OpenGL platform)
from vsrun.app.campaign import compose_campaign, make_plan, split_overrides
from vsrun.campaign.worker import PassTask, episode_of, outcome_row
from vsrun.episode.loop import run_episode

USAGE = __doc__.split("\n\n")[2]


def trace(result, every: float, rho1: float) -> None:
    """The time series every ``every`` s, from the first step an obstacle is within ``rho1`` of the robot."""
    ts = result.timeseries.trimmed()
    near = np.flatnonzero(ts.distance < rho1)
    if near.size == 0 or every <= 0.0:
        return
    dt = float(ts.t[1] - ts.t[0])
    stride = max(int(round(every / dt)), 1)
    print(f"{'t':>6} {'d_true':>7} {'d_sensed':>8} {'link':>4} {'nu2':>5} {'|e|':>8} {'act':>3} {'inf':>3} "
          f"{'|qd|max':>7}")
    for i in range(max(near[0] - stride, 0), ts.n, stride):
        window = slice(i, min(i + stride, ts.n))
        j = i + int(np.argmin(ts.distance[window]))  # the window's closest step
        print(f"{ts.t[j]:6.2f} {ts.distance[j]:7.4f} {ts.sensed_distance[j]:8.4f} {ts.control_link[j]:4d} "
              f"{ts.nu2[j]:5.2f} {ts.feature_error[j]:8.5f} {ts.active_barriers[j]:3d} "
              f"{int(ts.qp_infeasible[window].sum()):3d} {np.abs(ts.qd[j]).max():7.3f}")


def main(argv: list[str]) -> None:
    every = 0.1
    if "--every" in argv:
        k = argv.index("--every")
        every = float(argv[k + 1])
        argv = argv[:k] + argv[k + 2:]
    numbers = [a for a in argv if "=" not in a]
    if len(numbers) < 2:
        sys.exit(f"usage: {USAGE.strip()}")
    seed, indices = int(numbers[0]), [int(i) for i in numbers[1].split(",")]
    controllers = numbers[2].split(",") if len(numbers) > 2 else ["qp"]
    preset, campaign_overrides, episode_overrides = split_overrides([a for a in argv if "=" in a])
    cfg = compose_campaign(preset, campaign_overrides)
    cfg["n"], cfg["seed"], cfg["controllers"] = max(indices) + 1, seed, controllers
    plan = make_plan(cfg, episode_overrides)
    for i in indices:
        p = plan.passes[i]
        task = PassTask(p.index, p.duration_s, tuple(p.obstacle_specs()), tuple(p.arm_specs()))
        row = p.row()
        kind = (f"arm ({row['arm_aim']}, {row['arm_peak_speed_mps']:.2f} m/s)" if p.arm_specs() else
                f"{len(task.obstacles)} sphere(s), {row['o1_speed_mps']:.2f} m/s on link {row['o1_link']}")
        print(f"== pass {i} of seed {seed}: {kind}, {p.phase}, {p.duration_s} s")
        for name, spec in plan.specs.items():
            if name.split("@")[0] not in controllers:
                continue
            result = run_episode(episode_of(spec, task))
            m = outcome_row(result, spec.controller.nu1.rho2)
            print(f"-- {name}: {m['status']} ({m['reason']}); min distance {m['min_distance_m']:.4f} m on link "
                  f"{m['min_distance_link']}, ρ2 violated {m['safety_violated']}, environment "
                  f"{m['environment_contact'] or '-'}, infeasible steps {m['qp_infeasible_steps']}, interaction "
                  f"{m['interaction_start_s']}–{m['interaction_end_s']} s, relaxed {m['relaxed_time_s']} s")
            trace(result, every, spec.controller.barriers.detect_m)


if __name__ == "__main__":
    main(sys.argv[1:])
