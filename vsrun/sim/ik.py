"""Damped-least-squares inverse kinematics on the camera frame pose (Pinocchio), within joint limits.

:func:`case_study_configurations` gives (q_des, q_init) for any target pose and camera mount (cached in
memory, keyed by those values); the config conversion calls it when a run moves the target or the camera
away from the defaults that conf/robot/*.yaml was solved for. ``python -m vsrun.sim.ik`` solves the
defaults from conf/target/rectangle.yaml and conf/camera/default.yaml for every conf/robot/*.yaml (an arm
from its ``ik_seed``) and rewrites their ``q_des`` and ``q_init`` lines.
"""

from __future__ import annotations

import argparse
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

from vsrun.errors import ConfigError
from vsrun.robot.camera_robot import pose_to_q
from vsrun.robot.model import DEFAULT_MJCF, RobotModel, load_robot

__all__ = ["IKResult", "solve_camera_pose", "InitialDisplacement", "case_study_poses", "case_study_configurations",
           "main"]


@dataclass(slots=True)
class IKResult:
    q: np.ndarray
    error: float  # ‖log6(T⁻¹ T_des)‖ at q
    iterations: int
    converged: bool


def solve_camera_pose(robot: RobotModel, T_des: np.ndarray, q_seed: np.ndarray, *, damping: float = 1e-10,
                      posture_gain: float = 0.1, limit_margin: float = 0.05, tol: float = 1e-9,
                      max_iter: int = 2000) -> IKResult:
    """Joint configuration whose camera pose is ``T_des``, staying near ``q_seed`` and inside the limits.

    Newton steps on the LOCAL pose error e = log6(T(q)⁻¹ T_des) with J_e = Jlog6 · J_local (damped least
    squares), plus a null-space pull towards the seed posture; q is kept ``limit_margin`` rad inside the
    joint limits after every step.
    """
    target = pin.SE3(T_des[:3, :3], T_des[:3, 3])
    lo, hi = robot.q_min + limit_margin, robot.q_max - limit_margin
    q = np.clip(np.asarray(q_seed, dtype=float), lo, hi)
    err = np.inf
    for it in range(1, max_iter + 1):
        robot.update(q)
        current = pin.SE3(robot.camera_pose())
        delta = current.actInv(target)
        e = pin.log6(delta).vector
        err = float(np.linalg.norm(e))
        if err < tol:
            return IKResult(q, err, it, True)
        J = pin.Jlog6(delta) @ robot.camera_jacobian()
        JJt = J @ J.T + damping * np.eye(6)
        step = J.T @ np.linalg.solve(JJt, e)
        null = np.eye(robot.nq) - J.T @ np.linalg.solve(JJt, J)
        q = np.clip(q + step + null @ (posture_gain * (q_seed - q)), lo, hi)
    return IKResult(q, err, max_iter, False)


@dataclass(frozen=True, slots=True)
class InitialDisplacement:
    """The initial camera pose relative to the desired one, in the desired camera frame."""

    translation: tuple[float, float, float] = (0.05, 0.03, -0.08)  # m (z < 0: farther from the target)
    rot_z_deg: float = 25.0  # about the optical axis
    tilt_x_deg: float = 8.0
    tilt_y_deg: float = -6.0

    def matrix(self) -> np.ndarray:
        R = (pin.exp3(np.radians(self.rot_z_deg) * np.array([0.0, 0.0, 1.0]))
             @ pin.exp3(np.radians(self.tilt_x_deg) * np.array([1.0, 0.0, 0.0]))
             @ pin.exp3(np.radians(self.tilt_y_deg) * np.array([0.0, 1.0, 0.0])))
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, self.translation
        return T


def case_study_poses(target, depth: float, displacement: InitialDisplacement = InitialDisplacement()):
    """(T_des, T_init) world poses of the vision frame for the case studies."""
    from vsrun.sim.scene import camera_pose_over_target  # sim depends on robot, not the reverse

    T_des = camera_pose_over_target(target, depth)
    return T_des, T_des @ displacement.matrix()


@functools.lru_cache(maxsize=128)
def case_study_configurations(robot: str, center: tuple[float, float, float], yaw_deg: float, depth: float,
                              offset: tuple[float, float, float] = (0.0, 0.0, 0.0), model: str | None = None,
                              seed: tuple[float, ...] | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(q_des, q_init) of the case studies for a target at ``center``/``yaw_deg`` seen from ``depth``.

    An arm (``model``, its MJCF; camera mount ``offset`` on the flange): IK of the desired camera pose from
    the posture ``seed`` (``robot.ik_seed``: the arm's comfortable posture over the table), then of the
    initial pose from q_des; ``camera``: the two poses as free-camera coordinates. Tuples, so the cache
    cannot be mutated through a result.

    Raises:
        ConfigError: the arm cannot put the camera at one of the poses (naming the keys that set it).
    """
    from vsrun.sim.scene import FREE_CAMERA, TargetSpec  # sim depends on robot, not the reverse

    # The pose over the target depends on its centre and yaw only, not on its size or shape.
    target = TargetSpec(width=0.16, height=0.10, center=np.array(center, dtype=float), yaw_deg=yaw_deg)
    T_des, T_init = case_study_poses(target, depth)
    if robot == FREE_CAMERA:
        return tuple(pose_to_q(T_des)), tuple(pose_to_q(T_init))
    arm = load_robot(offset, model)
    if seed is None or len(seed) != arm.nq:
        raise ConfigError(f"robot.ik_seed: needs {arm.nq} joint angles (rad) for robot {robot}, got {seed!r}")
    des = solve_camera_pose(arm, T_des, np.array(seed))
    init = solve_camera_pose(arm, T_init, des.q)
    for name, res in (("q_des", des), ("q_init", init)):
        if not res.converged:
            raise ConfigError(f"target.center / target.yaw_deg / target.depth_des / camera.offset: the arm cannot "
                              f"reach the camera pose of robot.{name} (IK error {res.error:.2e})")
    return tuple(des.q), tuple(init.q)


def _fmt(q) -> str:
    return "[" + ", ".join(f"{v:.9f}" for v in q) + "]"


def _replace_line(text: str, key: str, value: str) -> str:
    """``text`` with its top-level ``key:`` line set to ``key: value`` (comments after it kept)."""
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.startswith(f"{key}:"):
            comment = line[line.index("#"):].rstrip("\n") if "#" in line else ""
            lines[i] = f"{key}: {value}" + (f"  {comment}" if comment else "") + "\n"
            return "".join(lines)
    raise ConfigError(f"{key}: no such line to regenerate")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--conf", type=Path, default=Path(__file__).resolve().parents[2] / "conf")
    args = parser.parse_args(argv)
    t_cfg = yaml.safe_load((args.conf / "target" / "rectangle.yaml").read_text())
    c_cfg = yaml.safe_load((args.conf / "camera" / "default.yaml").read_text())
    pose = (tuple(t_cfg["center"]), float(t_cfg["yaw_deg"]), float(t_cfg["depth_des"]))
    for path in sorted((args.conf / "robot").glob("*.yaml")):
        text = path.read_text()
        robot = yaml.safe_load(text)
        if robot["name"] == "camera":
            q_des, q_init = case_study_configurations("camera", *pose)
        else:
            q_des, q_init = case_study_configurations(robot["name"], *pose, tuple(c_cfg["offset"]),
                                                      str(DEFAULT_MJCF.parent / Path(robot["model"]).name),
                                                      tuple(robot["ik_seed"]))
        text = _replace_line(_replace_line(text, "q_des", _fmt(q_des)), "q_init", _fmt(q_init))
        path.write_text(text)
        print(f"{robot['name']}: q_des = {_fmt(np.degrees(q_des))} deg, q_init = {_fmt(np.degrees(q_init))} deg")


if __name__ == "__main__":
    main()
