"""Large displacements of the free camera (``robot=camera``, ``target=quad``) from the literature: does each
feature set reach the desired pose (``pose_reached``: 5 mm, 1°) or stop elsewhere with zero feature error?

Start poses are written as ViSP writes them, the pose cMo of the object in the start camera frame (translation,
then θu in degrees) with the desired cdMo = (0, 0, Z_d), and scaled to our desired depth Z* (each translation
times Z*/Z_d): the object frame is the desired camera frame moved to the target's centre.

    MUJOCO_GL=egl .venv/bin/python experiments/large_displacements.py [--sets tc,s,s_prime,points]
        [--poses name,...] [--random N [--seed S]] [--duration S] [--markdown] [--visp RESULTS.tsv]
        [--visp-poses FILE] [--visp-features FILE] [OVERRIDES...]

prints one row per start pose and feature set (status, final feature error, final pose error) and, with
``--markdown``, the table of docs/poses.md. ``--visp-poses FILE`` writes the quad's corners, the desired pose
and the start poses (the same scaled cMo) for ViSP's loop, experiments/visp_anchor, and exits; ``--visp
RESULTS.tsv`` adds that program's results as a column; ``--visp-features FILE`` compares ``tc`` with the features
that program wrote at each start (``--features FILE``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.spatial.transform import Rotation

import vsrun
from vsrun.robot.camera_robot import pose_to_q, q_to_pose
from vsrun.sim.scene import target_pose
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.features import get_feature_set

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
SETS = ("s", "s_prime", "points", "tc", "tc_points", "tc_region", "tc_plus")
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


def random_poses(n: int, seed: int, tilt_max: float, offset_max: float, overrides: list[str]) -> list[str]:
    """``n`` random starts added to :data:`POSES` (turn uniform over ±180°, tilt up to ``tilt_max`` degrees, offset
    up to ``offset_max`` m and depth 0.8–1.6 Z_d at ViSP's scale Z_d = 0.75 m), each with every corner at least
    20 px inside the image."""
    rng = np.random.default_rng(seed)
    probe = vsrun.compose_spec(None, BASE + overrides)
    mount, target = probe.scene.camera, probe.scene.target
    camera = PinholeCamera.from_fovy(mount.fovy_deg, mount.width, mount.height)
    flat = target.local_corners()
    local = np.column_stack([flat, np.zeros(len(flat)), np.ones(len(flat))])
    corners = (local @ target_pose(target).T)[:, :3]
    names = []
    while len(names) < n:
        axis = rng.normal(size=2)
        tilt = np.radians(rng.uniform(0.0, tilt_max)) * axis / np.linalg.norm(axis)
        turn = rng.uniform(-np.pi, np.pi)
        theta_u = (Rotation.from_rotvec([0.0, 0.0, turn]) * Rotation.from_rotvec([*tilt, 0.0])).as_rotvec()
        t = (*rng.uniform(-offset_max, offset_max, size=2), 0.75 * rng.uniform(0.8, 1.6))
        name = f"random {len(names) + 1}"
        POSES[name] = (t, tuple(np.degrees(theta_u)), 0.75, f"seed {seed}")
        T = q_to_pose(start_q(name, probe.estimator.z_des, np.asarray(probe.q_des)))
        xy, Z = camera.view(T, corners)
        if (Z > 0).all() and camera.fov_margin_px(xy) >= 20.0:
            names.append(name)
        else:
            del POSES[name]
    return names


def object_view(names: list[str], overrides: list[str]) -> tuple[np.ndarray, float, dict[str, np.ndarray]]:
    """The target's corners in the object frame (z = 0), the desired depth Z* (cdMo = (0, 0, Z*)) and each
    start's cMo, at our scale, as :func:`start_q` builds them."""
    probe = vsrun.compose_spec(None, BASE + overrides)
    z_star, q_des = probe.estimator.z_des, np.asarray(probe.q_des)
    target = probe.scene.target
    flat = target.local_corners()
    local = np.column_stack([flat, np.zeros(len(flat)), np.ones(len(flat))])
    cdMo = np.eye(4)
    cdMo[2, 3] = z_star
    T_wO = q_to_pose(q_des) @ cdMo
    corners = (np.linalg.inv(T_wO) @ target_pose(target) @ local.T).T[:, :3]
    if not np.allclose(corners[:, 2], 0.0, atol=1e-9):
        raise SystemExit("visp: the target is not parallel to the desired image plane")
    starts = {name: np.linalg.inv(q_to_pose(start_q(name, z_star, q_des))) @ T_wO for name in names}
    return corners, z_star, starts


def visp_problem(names: list[str], overrides: list[str]) -> str:
    """The input of experiments/visp_anchor: the corners in the object frame, cdMo and each start's cMo
    (translation in m, θu in rad), tab-separated."""
    corners, z_star, starts = object_view(names, overrides)
    lines = ["# vsrun's target corners (object frame, m), cdMo and start cMo (m, rad): large_displacements.py"]
    lines += [f"corner\t{X:.12g}\t{Y:.12g}" for X, Y, _ in corners]
    lines.append("desired\t0\t0\t" + f"{z_star:.12g}" + "\t0\t0\t0")
    for name, cMo in starts.items():
        cells = [*cMo[:3, 3], *Rotation.from_matrix(cMo[:3, :3]).as_rotvec()]
        lines.append(f"start\t{name}\t" + "\t".join(f"{v:.12g}" for v in cells))
    return "\n".join(lines) + "\n"


def compare_visp_features(path: str, names: list[str], overrides: list[str]) -> None:
    """Prints, per start, the largest difference between vsrun's ``tc`` and ViSP's features (the rows of
    experiments/visp_anchor ``--features``: s at the start, then s*), α compared modulo 2π."""
    corners, z_star, starts = object_view(names, overrides)

    def view(cMo: np.ndarray) -> dict:
        P = corners @ cMo[:3, :3].T + cMo[:3, 3]
        return {"points": P[:, :2] / P[:, 2:3], "depths": P[:, 2].copy()}

    cdMo = np.eye(4)
    cdMo[2, 3] = z_star
    fs = get_feature_set("tc").referenced(**view(cdMo))
    with open(path, encoding="utf-8") as f:
        visp = {cells[0]: np.array(cells[1:], dtype=float) for cells in (line.rstrip("\n").split("\t") for line in f)}
    worst = 0.0
    for name in names:
        ours = np.concatenate([fs.evaluate(**view(starts[name])).s, fs.evaluate(**view(cdMo)).s])
        diff = ours - visp[name]
        diff[[5, 11]] = np.remainder(diff[[5, 11]] + np.pi, 2.0 * np.pi) - np.pi
        worst = max(worst, float(np.abs(diff).max()))
        print(f"{name:20s} max |tc - ViSP| = {np.abs(diff).max():.2e} (at the start and at the goal)")
    print(f"largest difference over the starts: {worst:.2e}")


def read_visp(path: str) -> dict[str, dict]:
    """experiments/visp_anchor's result rows, by start name, as metrics (status, final_error, pose error)."""
    rows = {}
    with open(path, encoding="utf-8") as f:
        lines = [line.rstrip("\n").split("\t") for line in f if line.strip() and not line.startswith("#")]
    header, body = lines[0], lines[1:]
    for cells in body:
        r = dict(zip(header, cells, strict=True))
        rows[r["name"]] = {"status": r["status"], "final_error": float(r["final_error"]),
                           "pose_error_m": float(r["pose_error_mm"]) / 1e3,
                           "pose_error_deg": float(r["pose_error_deg"]), "pose_reached": r["pose_reached"] == "true"}
    return rows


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
    ap.add_argument("--random", type=int, default=0, help="run N random starts instead of --poses")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tilt-max", type=float, default=40.0, help="random starts: largest tilt (deg)")
    ap.add_argument("--offset-max", type=float, default=0.15, help="random starts: largest offset (m, ViSP scale)")
    ap.add_argument("--visp-poses", metavar="FILE", help="write the starts for experiments/visp_anchor and exit")
    ap.add_argument("--visp", metavar="RESULTS", help="add experiments/visp_anchor's results as a column")
    ap.add_argument("--visp-features", metavar="FILE", help="compare tc with experiments/visp_anchor --features")
    args, overrides = ap.parse_known_args(argv)
    sets = args.sets.split(",")
    poses = (random_poses(args.random, args.seed, args.tilt_max, args.offset_max, overrides) if args.random
             else args.poses.split(","))
    if args.visp_poses:
        with open(args.visp_poses, "w", encoding="utf-8") as f:
            f.write(visp_problem(poses, overrides))
        return
    if args.visp_features:
        compare_visp_features(args.visp_features, poses, overrides)
        return
    results: dict[tuple[str, str], dict] = {}
    if args.visp:
        visp = read_visp(args.visp)
        missing = [p for p in poses if p not in visp]
        if missing:
            raise SystemExit(f"--visp: {args.visp} has no row for {', '.join(missing)}")
        results.update({(p, "ViSP"): visp[p] for p in poses})
    for name in poses:
        for features in sets:
            m = run(name, features, args.duration, overrides)
            results[name, features] = m
            err = "-" if m["final_error"] is None else f"{m['final_error']:.2g}"
            print(f"{name:20s} {features:8s} {m['status']:14s} |s-s*| {err:8s} pose {1e3 * m['pose_error_m']:8.1f} mm "
                  f"{m['pose_error_deg']:7.2f} deg  reached={m['pose_reached']}", flush=True)
    if args.visp:
        sets = sets + ["ViSP"]
    if args.random:
        print("\nreached the pose: " + ", ".join(
            f"{f} {sum(results[p, f]['pose_reached'] for p in poses)}/{len(poses)}" for f in sets))
        both_fail = [p for p in poses if not any(results[p, f]["pose_reached"] for f in sets)]
        print(f"reached by none of the sets: {', '.join(both_fail) or 'none'}")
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
