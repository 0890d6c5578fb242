"""The line-of-sight barrier: the cone distance against brute force, its rows against finite differences of the
real motion (the arm's joints, a sphere and a human-arm capsule moving), off unless asked for, and soft."""

import functools
import json

import numpy as np
import pytest

import vsrun
from vsrun.control.barriers import BarrierParams, BarrierSet
from vsrun.control.barriers.los import cone_distance, los_distance
from vsrun.control.context import ControllerContext
from vsrun.control.params import ControllerParams
from vsrun.control.state import StepState
from vsrun.episode.loop import Episode, camera_view
from vsrun.errors import ConfigError


@functools.cache
def episode() -> Episode:
    return Episode(vsrun.compose_spec("case1", []))


def brute_cone(O, P, C, R, n=20001):
    """min over a grid of u (and over the rows of ``O``, points (..., 3)) of |O − X(u)| − (1 − u) R."""
    u = np.linspace(0.0, 1.0, n)
    X = P + u[:, None] * (C - P)
    O = np.reshape(O, (-1, 1, 3))
    return float((np.linalg.norm(O - X, axis=2) - (1.0 - u) * R).min())


def test_cone_distance_is_the_minimum_over_the_axis_and_contains_every_line_of_sight():
    rng = np.random.default_rng(0)
    P, C, R = np.zeros(3), np.array([0.05, -0.02, 0.4]), 0.09
    for _ in range(200):
        O = rng.normal(scale=0.3, size=3) + 0.5 * C
        g, u, diff = cone_distance(O, P, C, R)
        assert g == pytest.approx(brute_cone(O, P, C, R), abs=1e-7)
        assert 0.0 <= u <= 1.0 and np.allclose(diff, P + u * (C - P) - O)
    # a point on a line of sight from C to a point of the target disc is inside (g ≤ 0)
    axis = (C - P) / np.linalg.norm(C - P)
    for _ in range(100):
        radial = rng.normal(size=3)
        radial -= (radial @ axis) * axis
        edge = P + R * rng.uniform() * radial / np.linalg.norm(radial)
        assert cone_distance(C + rng.uniform() * (edge - C), P, C, R)[0] <= 1e-12


def test_segment_distance_is_the_minimum_over_the_segment():
    rng = np.random.default_rng(1)
    P, C, R = np.zeros(3), np.array([0.0, 0.03, 0.35]), 0.08
    for _ in range(20):
        A, B = rng.normal(scale=0.25, size=(2, 3)) + 0.5 * C
        g, u, v, diff = los_distance(A, B, P, C, R)
        brute = brute_cone(A + np.linspace(0.0, 1.0, 1001)[:, None] * (B - A), P, C, R, 1001)  # above the minimum
        assert brute - 1e-5 <= g <= brute + 1e-9
        assert np.allclose(diff, P + u * (C - P) - (A + v * (B - A)))


def _barriers(capsule_obstacles=False, n_obstacles=1, **kw):
    ep = episode()
    robot = ep.robot
    params = ControllerParams(kind="qp", barriers=BarrierParams(los=True, los_detect_m=0.3, **kw))
    ctx = ControllerContext(
        n_features=6, n_kept=3, partitioned=True, q_posture=ep.q_des, q_min=robot.q_min, q_max=robot.q_max,
        qd_max=robot.qd_max, dt=0.01, camera=ep.camera, n_obstacles=n_obstacles,
        n_capsules=len(robot.capsule_radii), n_points=4, obstacle_radii=(0.05,) * n_obstacles,
        capsule_obstacles=capsule_obstacles)
    return BarrierSet.of(params, ctx)


def _state(q, obstacle, velocity, capsule):
    ep = episode()
    s = StepState(ep.robot, 1, 0.01)
    s.update_kinematics(0.0, q)
    s.xy, s.Z = camera_view(ep.robot.camera_pose(), ep.corners, ep.camera)
    if capsule:
        s.update_obstacle_segments(obstacle[None], np.array([0.05]), velocity[None])
    else:
        s.update_obstacles(obstacle[None], np.array([0.05]), velocity[None])
    return s


def _los_rows(q, obstacle, velocity, capsule):
    barriers = _barriers(capsule)
    rows = barriers.fill(_state(q, obstacle, velocity, capsule))
    span = barriers.span("los")
    return rows.value[span].copy(), rows.jacobian[span].copy(), rows.rate[span].copy()


def _beside_the_cone(q):
    """A point 60 % of the way from the target's centre to the camera, 15 cm off the axis."""
    ep = episode()
    ep.robot.update(q)
    T = ep.robot.camera_pose()
    P, C = ep.corners.mean(axis=0), T[:3, 3]
    return P + 0.6 * (C - P) + 0.15 * T[:3, 0]


@pytest.mark.parametrize("capsule", [False, True], ids=["sphere", "arm capsule"])
def test_los_rows_match_finite_differences_of_the_motion(capsule):
    ep = episode()
    rng = np.random.default_rng(3)
    q = ep.q_des + rng.normal(scale=0.02, size=ep.robot.nq)
    mid = _beside_the_cone(q)
    if capsule:  # a forearm across the cone's side, its ends moving apart
        along = np.cross(mid - ep.corners.mean(axis=0), [0.0, 0.0, 1.0])
        obstacle = np.array([mid - 0.1 * along / np.linalg.norm(along), mid + 0.2 * along / np.linalg.norm(along)])
        velocity = np.array([[0.1, -0.3, 0.05], [-0.2, 0.1, 0.3]])
    else:
        obstacle, velocity = mid, np.array([0.1, -0.3, 0.05])
    h0, G, rate = _los_rows(q, obstacle, velocity, capsule)
    assert h0.shape == (1,) and h0[0] > 0.0
    eps, dq = 1e-6, rng.normal(size=ep.robot.nq)
    h_plus = _los_rows(q + eps * dq, obstacle, velocity, capsule)[0]
    h_minus = _los_rows(q - eps * dq, obstacle, velocity, capsule)[0]
    np.testing.assert_allclose((h_plus - h_minus) / (2 * eps), G @ dq, rtol=1e-5, atol=1e-6)
    dt = 1e-6
    moved = _los_rows(q, obstacle + velocity * dt, velocity, capsule)[0]
    np.testing.assert_allclose((moved - h0) / dt, rate, rtol=1e-4, atol=1e-5)


def test_los_is_off_by_default_soft_and_its_gain_checked():
    ep = episode()
    assert ep.controller.ctx.obstacle_radii == tuple(ep.radii.tolist())
    assert "los" not in {b.name for b in BarrierSet.of(ControllerParams(kind="qp"), ep.controller.ctx).barriers
                         if b.max_rows}
    barriers = _barriers()
    q = ep.q_des
    rows = barriers.fill(_state(q, _beside_the_cone(q), np.zeros(3), False))
    assert not rows.hard[barriers.span("los")].any()
    barriers.fill(_state(q, _beside_the_cone(q) + 2.0, np.zeros(3), False))
    span = barriers.span("los")
    assert span.stop == span.start  # beyond los_detect_m: no row
    with pytest.raises(ConfigError, match="los_gamma"):
        BarrierParams(los_gamma=200.0).check_period(0.01)
    with pytest.raises(ConfigError, match="los_margin_m"):
        BarrierParams(los_margin_m=-1.0)


def _cone_clearance(table, corners, radius):
    """The smallest distance (m) of the obstacle's surface to the camera–target cone over an episode's table."""
    P = corners.mean(axis=0)
    R = float(np.linalg.norm(corners - P, axis=1).max())
    cams = table[["camera_x_m", "camera_y_m", "camera_z_m"]].to_numpy()
    obst = table[["obstacle_1_x_m", "obstacle_1_y_m", "obstacle_1_z_m"]].to_numpy()
    return min(cone_distance(o, P, c, R)[0] for o, c in zip(obst, cams, strict=True)) - radius


def test_cli_los_barrier_keeps_the_crossing_sphere_further_from_the_line_of_sight(tmp_path):
    """``controller.barriers.los=true`` through the CLI on the occlusion scenario (a sphere crossing the
    camera–target cone): the camera swings the cone away, so the sphere comes less deep into it than without
    the barrier, and the pass stays safe."""
    import pandas as pd
    from typer.testing import CliRunner

    from vsrun.app.cli import app

    clearance = {}
    for los in ("false", "true"):
        out = tmp_path / los
        res = CliRunner().invoke(app, ["run", "experiment=case1", "controller=qp", "scenario=occlusion",
                                       "scenario.duration_s=10.5", f"controller.barriers.los={los}", "record=off",
                                       "record.figures=false", f"hydra.run.dir={out}"])
        assert res.exit_code in (0, 1), res.output
        metrics = json.loads((out / "metrics.json").read_text())
        assert metrics["min_distance_m"] > 0.0 and not metrics["qp_infeasible_steps"], metrics
        clearance[los] = _cone_clearance(pd.read_parquet(out / "timeseries.parquet"), episode().corners, 0.04)
    assert clearance["false"] < -0.03 and clearance["true"] > clearance["false"] + 0.02, clearance
