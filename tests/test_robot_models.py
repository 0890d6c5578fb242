"""The checks every arm of conf/robot/ must pass (docs/robots.md): each test runs once per arm, so a robot
added as one model file and one config file goes through all of them.

- its kinematics against the manufacturer's published table (the DH parameters below), implemented here
  in numpy, independently of Pinocchio and MuJoCo: flange pose and Jacobian at random configurations;
- MuJoCo and Pinocchio agree on the same MJCF (bodies, camera site, camera Jacobian);
- the camera twist Jacobian (eq. 2) and J_P (eq. 22) against finite differences of the real motion;
- the model's tables: limits, speed limits, capsules, the camera conventions;
- its case studies (cases.case1 / case2 of its config) converge with the published law.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from cli_helpers import run_vsrun
from robots import ARMS, CONFIGS, OFFSET, arm, arms, model_path

from vsrun.app.config import compose_spec
from vsrun.episode.loop import run_episode
from vsrun.outputs.view import verify_recording
from vsrun.robot.model import CAMERA_MOUNT, CAMERA_SITE, capsule_table, robot_spec

TOL = 1e-12  # m and rad: the DH table and the MJCF describe the same chain, up to rounding
FD_TOL = 1e-7  # central differences with h = 1e-6 rad
PI2 = math.pi / 2


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    T = np.eye(4)
    T[i, i], T[i, j], T[j, i], T[j, j] = c, -s, s, c
    return T


def _trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = x, y, z
    return T


def _lwr4(q):
    """KUKA LWR 4, lwr_description: every joint offset along z of the previous frame, axes z, -y, z, +y, z,
    -y, z; the flange is joint 7's frame. Yields (axis frame of joint i, its unit axis), then the flange."""
    T = np.eye(4)
    offsets = (0.11, 0.2005, 0.2, 0.2, 0.2, 0.19, 0.078)
    axes = (("z", 1), ("y", -1), ("z", 1), ("y", 1), ("z", 1), ("y", -1), ("z", 1))
    for off, (axis, sign), qi in zip(offsets, axes, q, strict=True):
        T = T @ _trans(z=off)
        yield T, T[:3, "xyz".index(axis)] * sign
        T = T @ _rot(axis, sign * qi)
    yield T, None


def _panda(q):
    """Franka Emika Panda, Franka's modified DH table (Craig): T_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(q_i) Tz(d_i),
    rows (a_{i-1}, d_i, alpha_{i-1}); the flange 0.107 m along z7."""
    T = np.eye(4)
    rows = ((0.0, 0.333, 0.0), (0.0, 0.0, -PI2), (0.0, 0.316, PI2), (0.0825, 0.0, PI2), (-0.0825, 0.384, -PI2),
            (0.0, 0.0, PI2), (0.088, 0.0, PI2))
    for (a, d, alpha), qi in zip(rows, q, strict=True):
        T = T @ _rot("x", alpha) @ _trans(x=a)
        yield T, T[:3, 2]
        T = T @ _rot("z", qi) @ _trans(z=d)
    yield T @ _trans(z=0.107), None


def _ur5e(q):
    """Universal Robots UR5e, the published standard DH table: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i), rows
    (a_i, d_i, alpha_i); joint i turns about z of frame i-1; the flange is frame 6."""
    T = np.eye(4)
    rows = ((0.0, 0.1625, PI2), (-0.425, 0.0, 0.0), (-0.3922, 0.0, 0.0), (0.0, 0.1333, PI2), (0.0, 0.0997, -PI2),
            (0.0, 0.0996, 0.0))
    for (a, d, alpha), qi in zip(rows, q, strict=True):
        yield T, T[:3, 2]
        T = T @ _rot("z", qi) @ _trans(z=d) @ _trans(x=a) @ _rot("x", alpha)
    yield T, None


# The manufacturer's table of every arm in conf/robot/: a new robot adds its own here (docs/robots.md).
PUBLISHED = {"lwr4": _lwr4, "panda": _panda, "ur5e": _ur5e}


def published_fk(name: str, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flange pose (4, 4) and its geometric Jacobian (6, nq), world axes at the flange, from the table."""
    frames = list(PUBLISHED[name](q))
    T = frames[-1][0]
    J = np.zeros((6, len(q)))
    for i, (F, z) in enumerate(frames[:-1]):
        J[:3, i] = np.cross(z, T[:3, 3] - F[:3, 3])
        J[3:, i] = z
    return T, J


def _configurations(robot, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return robot.q_min + rng.random((n, robot.nq)) * (robot.q_max - robot.q_min)


def test_every_arm_has_its_published_table():
    assert set(ARMS) <= set(PUBLISHED), "add the manufacturer's kinematic table of the new arm to PUBLISHED"
    assert {"lwr4", "panda", "ur5e"} <= set(ARMS)


@arms
def test_flange_pose_and_jacobian_match_the_published_table(name):
    robot = arm(name)
    model, data = robot.model, robot.model.createData()
    flange = model.getFrameId("flange")
    assert flange < model.nframes, "the model needs a site 'flange' (the manufacturer's tool flange)"
    mj = robot_spec(OFFSET, model_path(name)).compile()
    d = mujoco.MjData(mj)
    site = mj.site("flange").id
    for q in _configurations(robot, 25, seed=1):
        T, J = published_fk(name, q)
        pin.framesForwardKinematics(model, data, q)
        oMf = data.oMf[flange]
        np.testing.assert_allclose(oMf.translation, T[:3, 3], atol=TOL)
        np.testing.assert_allclose(oMf.rotation, T[:3, :3], atol=TOL)
        pin.computeJointJacobians(model, data, q)
        np.testing.assert_allclose(pin.getFrameJacobian(model, data, flange, pin.LOCAL_WORLD_ALIGNED), J, atol=TOL)
        d.qpos[:] = q
        mujoco.mj_forward(mj, d)
        np.testing.assert_allclose(d.site_xpos[site], T[:3, 3], atol=TOL)
        np.testing.assert_allclose(d.site_xmat[site].reshape(3, 3), T[:3, :3], atol=TOL)
        # the camera: the configured offset in the flange frame, optical axis along the flange z
        robot.update(q)
        C = robot.camera_pose()
        np.testing.assert_allclose(C[:3, 3], T[:3, 3] + T[:3, :3] @ np.array(OFFSET), atol=TOL)
        np.testing.assert_allclose(C[:3, 2], T[:3, 2], atol=TOL)


@arms
def test_pinocchio_and_mujoco_agree_on_the_model(name):
    robot = arm(name)
    mj = robot_spec(OFFSET, model_path(name)).compile()
    d = mujoco.MjData(mj)
    jacp, jacr = np.zeros((3, robot.nq)), np.zeros((3, robot.nq))
    s = mj.site(CAMERA_SITE).id
    for q in _configurations(robot, 10, seed=2):
        robot.update(q)
        d.qpos[:] = q
        mujoco.mj_forward(mj, d)
        T, R = robot.camera_pose(), d.site_xmat[s].reshape(3, 3)
        np.testing.assert_allclose(T[:3, 3], d.site_xpos[s], atol=1e-9)
        np.testing.assert_allclose(T[:3, :3], R, atol=1e-9)
        mujoco.mj_jacSite(mj, d, jacp, jacr, s)
        np.testing.assert_allclose(robot.camera_jacobian(), np.vstack([R.T @ jacp, R.T @ jacr]), atol=1e-9)
        cam = d.cam_xmat[mj.camera("eye").id].reshape(3, 3)  # the rendering camera: 180 deg about x
        np.testing.assert_allclose(cam, R @ np.diag([1.0, -1.0, -1.0]), atol=1e-9)
        ends = robot.capsules()
        for k, capsule in enumerate(robot.capsule_names):
            g = mj.geom(capsule).id
            half = d.geom_xmat[g].reshape(3, 3)[:, 2] * mj.geom_size[g, 1]
            np.testing.assert_allclose(ends[k], [d.geom_xpos[g] + half, d.geom_xpos[g] - half], atol=1e-9)


def _log_relative(T0: np.ndarray, T1: np.ndarray) -> np.ndarray:
    return pin.log6(pin.SE3(T0).actInv(pin.SE3(T1))).vector


def _body_placement(robot, body: str) -> pin.SE3:
    """A body frame's world placement at the last update (RobotModel itself reads only the joint placements)."""
    pin.updateFramePlacements(robot.model, robot.data)
    return robot.data.oMf[robot.model.getFrameId(body, pin.BODY)].copy()


@arms
def test_camera_and_point_jacobians_against_finite_differences(name):
    """J (eq. 2: the camera twist in its own frame) and every capsule's J_P (eq. 22) move the camera and a
    point fixed to the link as the real motion does."""
    robot = arm(name)
    bodies = [c.body for c in capsule_table(robot_spec(OFFSET, model_path(name)).compile())]
    rng = np.random.default_rng(3)
    h = 1e-6
    lo, hi = robot.q_min + 0.01, robot.q_max - 0.01
    for q in _configurations(robot, 5, seed=3):
        q = np.clip(q, lo, hi)
        robot.update(q)
        J = robot.camera_jacobian()
        ends = robot.capsules()
        K = len(robot.capsule_names)
        # a point near each capsule (beside its axis), fixed to the capsule's body
        points = ends[:, 0] + rng.random((K, 1)) * (ends[:, 1] - ends[:, 0]) + rng.normal(0.0, 0.05, (K, 3))
        local = [_body_placement(robot, b).actInv(p) for b, p in zip(bodies, points, strict=True)]
        J_P = [robot.point_jacobian(k, points[k]).copy() for k in range(K)]
        fd, fd_P = np.zeros((6, robot.nq)), np.zeros((K, 3, robot.nq))
        for i in range(robot.nq):
            dq = np.zeros(robot.nq)
            dq[i] = h
            robot.update(q + dq)
            Tp, pp = robot.camera_pose(), [_body_placement(robot, b).act(p) for b, p in zip(bodies, local, strict=True)]
            robot.update(q - dq)
            Tm, pm = robot.camera_pose(), [_body_placement(robot, b).act(p) for b, p in zip(bodies, local, strict=True)]
            fd[:, i] = _log_relative(Tm, Tp) / (2 * h)
            fd_P[:, :, i] = (np.array(pp) - np.array(pm)) / (2 * h)
        np.testing.assert_allclose(J, fd, atol=FD_TOL)
        np.testing.assert_allclose(np.array(J_P), fd_P, atol=FD_TOL)


@arms
def test_tables_of_the_model(name):
    robot = arm(name)
    mj = robot_spec(OFFSET, model_path(name)).compile()
    assert robot.nq == mj.nu == len(CONFIGS[name]["q_des"]) == len(CONFIGS[name]["ik_seed"])
    assert np.all(robot.q_min < robot.q_max) and np.all(np.isfinite(robot.q_min)) and np.all(np.isfinite(robot.q_max))
    assert np.all((robot.qd_max > 0.5) & (robot.qd_max < 2 * math.pi))  # rad/s: a real arm's speed limits
    assert np.all(mj.actuator_forcelimited) and np.all(mj.actuator_forcerange[:, 1] > 0)
    # one capsule at least on every moving link, the camera housing last, radii of a real arm
    np.testing.assert_array_equal(np.unique(robot.capsule_link), np.arange(1, robot.nq + 2))
    assert robot.capsule_names[-1] == "camera_body" and robot.capsule_link[-1] == robot.nq + 1
    assert np.all((robot.capsule_radii >= 0.02) & (robot.capsule_radii <= 0.08))
    assert {c.body for c in capsule_table(mj)} >= {CAMERA_MOUNT}
    # the arm does not collide with itself (contype 1 / conaffinity 0) but with the table and the floor
    robot_geoms = [g for g in range(mj.ngeom) if mj.geom_bodyid[g] != 0]
    assert np.all(mj.geom_contype[robot_geoms] == 1) and np.all(mj.geom_conaffinity[robot_geoms] == 0)
    moving = mj.body_weldid != 0  # bodies below a joint: gravity-compensated, as the real arm's controller does
    assert np.all(mj.body_gravcomp[moving] == 1.0)


@arms
def test_desired_pose_is_well_conditioned_and_clear_of_the_table(name):
    """At q_des the camera Jacobian has full rank with margin, and no link touches the table or the floor."""
    spec = compose_spec(None, [f"robot={name}"])
    robot = arm(name)
    robot.update(spec.q_des)
    sv = np.linalg.svd(robot.camera_jacobian(), compute_uv=False)
    assert sv[-1] > 0.1, sv
    ends, radii = robot.capsules(), robot.capsule_radii
    assert np.all(ends[..., 2].min(axis=1) - radii > 0.0)  # above the floor
    from vsrun.sim.world import World

    world = World(spec.scene)
    world.reset(spec.q_des)
    assert world.contacts() == []


@arms
@pytest.mark.parametrize("case", ["case1", "case2"])
def test_case_studies_converge(name, case):
    """The paper's two passes, placed for this arm (cases.<case> of its config), with the published law:
    the obstacle comes within rho1 (an interaction), nothing collides and the full task converges again."""
    spec = compose_spec(case, [f"robot={name}", "record=off"])
    np.testing.assert_array_equal(spec.scene.obstacles[0].waypoints, CONFIGS[name]["cases"][case][0]["waypoints"])
    m = run_episode(spec).metrics
    assert m["status"] == "converged", m["reason"]
    assert 0.0 < m["min_distance_m"] < 0.3
    assert m["relaxed_time_s"] > 0.5 and m["resume_time_s"] is not None
    assert not m["features_left_fov"] and m["environment_contact"] is None


@arms
def test_case_study_runs_from_the_command_line_with_every_output(name, tmp_path):
    """``vsrun case2 robot=<arm>`` past the pass: its obstacle, the Rerun recording and the snapshots."""
    proc = run_vsrun("case2", f"robot={name}", "scenario.duration_s=6", "record=save", "record.figures=true",
                     cwd=tmp_path)
    assert "Traceback" not in proc.stderr and proc.returncode in (0, 1), proc.stderr
    run = Path(proc.stdout.strip().splitlines()[-1].removeprefix("outputs: "))
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["min_distance_m"] < 0.3 and metrics["interaction_start_s"] is not None  # it met the obstacle
    assert metrics["environment_contact"] is None
    verify_recording(run / "recording.rrd")
    assert (run / "figures" / "snapshots.png").stat().st_size > 0
