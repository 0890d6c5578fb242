"""Large displacements of the free camera (``robot=camera``, ``target=quad``) from the literature: does each
feature set reach the desired pose (``pose_reached``: 5 mm, 1°) or stop elsewhere with zero feature error?

Start poses are written as ViSP writes them, the pose cMo of the object in the start camera frame (translation,
then θu in degrees) with the desired cdMo = (0, 0, Z_d), and scaled to our desired depth Z* (each translation
times Z*/Z_d): the object frame is the desired camera frame moved to the target's centre.

    MUJOCO_GL=egl .venv/bin/python experiments/large_displacements.py [--sets tc,s,s_prime,points]
        [--poses name,...] [--duration S] [--markdown] [OVERRIDES...]

prints one row per start pose and feature set (status, final feature error, final pose error) and, with
``--markdown``, the table of docs/poses.md.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.spatial.transform import Rotation

import vsrun
from vsrun.robot.camera_robot import pose_to_q, q_to_pose

# name: (cMo translation (m), θu (deg), desired depth Z_d of the source (m), where it comes from)
POSES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float], float, str]] = {
    **{f"turn {d}": ((0.0, 0.0, 0.75), (0.0, 0.0, float(d)), 0.75, "pure rotation about the optical axis")
       for d in (30, 60, 90, 120, 150, 170, 180)},
    "ibvs-4pts": ((0.15, -0.1, 1.0), (10.0, -10.0, 50.0), 0.75, "ViSP tutorial-ibvs-4pts start"),
    "ibvs-4pts turn 150": ((0.15, -0.1, 1.0), (10.0, -10.0, 150.0), 0.75, "the same, turned 150°"),
    "servoMomentPoints": ((0.05, 0.1, 1.5), (30.0, 20.0, -15.0), 1.0, "ViSP example servoMomentPoints start"),
    "tilt 35 offset": ((0.1, 0.05, 0.9), (35.0, 0.0, 0.0), 0.75, "tilt 35° about x, offset"),
    "tilt 30 turn 120": ((-0.08, 0.1, 0.85), (0.0, 30.0, 120.0), 0.75, "tilt 30° about y, turn 120°"),
    "ibvs-4pts turn 180": ((0.15, -0.1, 1.0), (10.0, -10.0, 180.0), 0.75, "ViSP's start turned 180°"),
    "tilt 45 offset": ((0.15, 0.1, 1.0), (45.0, 0.0, 0.0), 0.75, "tilt 45° about x, offset"),
    "tilt 35 turn 170": ((0.1, -0.1, 0.9), (30.0, 20.0, 170.0), 0.75, "tilt 35°, turn 170°, offset"),
}
SETS = ("s", "s_prime", "points", "tc", "tc_points")
BASE = ["robot=camera", "target=quad", "controller=ibvs", "record=off", "record.figures=false"]


def start_q(name: str, z_star: float, q_des: np.ndarray) -> np.ndarray:
    """The free camera's q = (position, rotation vector) at start pose ``name``: T_wc = T_wO · cMo⁻¹, with the
    object frame T_wO = T_wc* · cdMo (cdMo = translation (0, 0, Z*))."""
    t, theta_u, z_d, _ = POSES[name]
    cMo = np.eye(4)
    cMo[:3, :3] = Rotation.from_rotvec(np.radians(theta_u)).as_matrix()
    cMo[:3, 3] = np.asarray(t) * (z_star / z_d)
    cdMo = np.eye(4)
    cdMo[2, 3] = z_star
    return pose_to_q(q_to_pose(q_des) @ cdMo @ np.linalg.inv(cMo))


def run(name: str, features: str, duration: float, overrides: list[str]) -> dict:
    probe = vsrun.compose_spec(None, BASE + overrides)
    q0 = start_q(name, probe.estimator.z_des, np.asarray(probe.q_des))
    q_init = "robot.q_init=[" + ",".join(f"{v:.12f}" for v in q0) + "]"
    spec = vsrun.compose_spec(None, BASE + [f"features={features}", q_init, f"scenario.duration_s={duration}"]
                              + overrides)
    return vsrun.run_episode(spec).metrics


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", default=",".join(SETS))
    ap.add_argument("--poses", default=",".join(POSES))
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--markdown", action="store_true")
    args, overrides = ap.parse_known_args(argv)
    sets, poses = args.sets.split(","), args.poses.split(",")
    results: dict[tuple[str, str], dict] = {}
    for name in poses:
        for features in sets:
            m = run(name, features, args.duration, overrides)
            results[name, features] = m
            err = "-" if m["final_error"] is None else f"{m['final_error']:.2g}"
            print(f"{name:20s} {features:8s} {m['status']:14s} |s-s*| {err:8s} pose {1e3 * m['pose_error_m']:8.1f} mm "
                  f"{m['pose_error_deg']:7.2f} deg  reached={m['pose_reached']}", flush=True)
    if args.markdown:
        print("\n| start pose | " + " | ".join(sets) + " |\n|---|" + "---|" * len(sets))
        for name in poses:
            cells = []
            for features in sets:
                m = results[name, features]
                mark = "**reached**" if m["pose_reached"] else m["status"]
                cells.append(f"{mark}: {1e3 * m['pose_error_m']:.1f} mm, {m['pose_error_deg']:.1f}°")
            print(f"| {name} ({POSES[name][3]}) | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
