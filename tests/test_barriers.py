"""Barriers of the control step against finite differences of the real motion: move q (Pinocchio
kinematics of every arm of conf/robot/), move the obstacle, move the camera; and the barrier QPs keep their
rows."""

import contextlib
import functools
from dataclasses import dataclass, replace

import numpy as np
import pytest
from robots import ARMS

import vsrun
from vsrun.control.barriers import BarrierParams, BarrierSet, barrier_classes, joint_bounds
from vsrun.control.barriers.obstacle import retreat_deficit
from vsrun.control.controllers.base import ControllerContext, make_controller
from vsrun.control.params import ControllerParams
from vsrun.control.state import StepState
from vsrun.episode.loop import Episode, build_robot, camera_view
from vsrun.errors import ConfigError
from vsrun.safety.environment import Box, capsule_box_distances, environment_boxes
from vsrun.safety.proximity import ProximityParams
from vsrun.sim.world import World

RADII = np.array([0.06])


@dataclass(frozen=True)
class Arm:
    """One arm's case-1 episode, built once: its kinematics, world, camera and environment boxes."""

    robot: object
    world: World
    episode: Episode
    boxes: list
    q: np.ndarray

    @property
    def camera(self):
        return self.episode.camera


@functools.cache
def arm_context(name: str) -> Arm:
    spec = vsrun.compose_spec("case1", [f"robot={name}"])
    world = World(spec.scene)
    return Arm(build_robot(spec), world, Episode(spec), environment_boxes(world.model),
               np.array(spec.q_des, dtype=float))


LWR = arm_context("lwr4")
SPEC, ROBOT, WORLD, EPISODE = LWR.episode.spec, LWR.robot, LWR.world, LWR.episode
CAMERA, BOXES, Q = LWR.camera, LWR.boxes, LWR.q


def state_at(q, centers, velocity, t=0.0, arm=LWR):
    s = StepState(arm.robot, centers.shape[0], 0.01)
    s.update_kinematics(t, q)
    xy, Z = camera_view(arm.robot.camera_pose(), arm.episode.corners, arm.camera)
    s.xy, s.Z, s.fov_margin_px = xy, Z, arm.camera.fov_margin_px(xy)
    s.update_obstacles(centers, RADII[: centers.shape[0]], velocity)
    return s


def barrier_set(params=None, without=(), arm=LWR):
    params = ControllerParams(kind="qp", nu1=ProximityParams(rho2=0.05),
                              barriers=params or BarrierParams(fov_detect_px=1e4, env_detect_m=1.0))
    robot = arm.robot
    return BarrierSet.of(params, ControllerContext(
        n_features=6, n_kept=3, partitioned=True, q_posture=arm.q, q_min=robot.q_min, q_max=robot.q_max,
        qd_max=robot.qd_max, dt=0.01, camera=arm.camera, boxes=arm.boxes, n_obstacles=1,
        n_capsules=len(robot.capsule_radii), n_points=4), without=without)


def rows_of(state, params=None, arm=LWR):
    """Values, Jacobians, rates, and the name of the barrier of each row."""
    barriers = barrier_set(params, arm=arm)
    rows = barriers.fill(state)
    n = rows.n
    kind = np.empty(n, dtype=object)
    for b in barriers.barriers:
        kind[barriers.span(b.name)] = b.name
    return rows.value[:n].copy(), rows.jacobian[:n].copy(), rows.rate[:n].copy(), kind


def test_every_barrier_module_registers_its_barrier():
    """The barriers found in the package, in the order of their rows, each with its row bound."""
    assert [(b.name, b.soft) for b in barrier_classes()] == [("obstacle", False), ("environment", False),
                                                              ("fov", True), ("los", True)]
    K = len(ROBOT.capsule_radii)
    assert barrier_set().rows.value.shape[0] == 1 * K + K * len(BOXES) + 4 * 4
    assert [b.name for b in barrier_set(without=("fov",)).barriers] == ["obstacle", "environment", "los"]


def near_elbow(arm=LWR):
    """An obstacle 4 cm (surface) off the elbow capsule at q_des, moving."""
    robot = arm.robot
    robot.update(arm.q)
    ends = robot.capsules()
    mid = ends[3].mean(axis=0)
    centre = mid + np.array([0.0, 1.0, 0.0]) * (robot.capsule_radii[3] + RADII[0] + 0.04)
    return centre[None], np.array([[0.1, -0.3, 0.05]])


@pytest.mark.parametrize("name", ARMS)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_barrier_jacobians_match_finite_differences_of_the_motion(seed, name):
    arm = arm_context(name)
    rng = np.random.default_rng(seed)
    centers, v = near_elbow(arm)
    # off q_des: there the Panda's and the UR5e's wrist capsules lie exactly level, a kink of their distance
    # to the table and the floor (a whole segment is closest), where no derivative exists
    q = arm.q + rng.normal(scale=0.02, size=arm.robot.nq)
    base = state_at(q, centers, v, arm=arm)
    # the separation distance's speed term is held for the step (the barrier's d_s, not differentiated): the
    # rows of the geometry alone
    p = BarrierParams(fov_detect_px=1e4, env_detect_m=1.0, sp_age=0.0, sp_periods=0.0, sp_reaction_s=0.0,
                      sp_retreat=0.0)
    h0, G, rate, kind = rows_of(base, p, arm=arm)
    assert {"obstacle", "environment", "fov"} <= set(kind.tolist())
    dq = rng.normal(size=arm.robot.nq)
    eps = 1e-6
    h_plus = rows_of(state_at(q + eps * dq, centers, v, arm=arm), p, arm=arm)[0]
    h_minus = rows_of(state_at(q - eps * dq, centers, v, arm=arm), p, arm=arm)[0]
    assert h_plus.shape == h0.shape  # the same rows (nothing crossed a detection distance)
    np.testing.assert_allclose((h_plus - h_minus) / (2 * eps), G @ dq, rtol=1e-4, atol=1e-6)
    # moving obstacle: ∂h/∂t from the obstacle displacement over dt (the rows of the obstacle only)
    dt = 1e-6
    moved = rows_of(state_at(q, centers + v * dt, v, arm=arm), p, arm=arm)[0]
    obstacle = kind == "obstacle"
    np.testing.assert_allclose((moved - h0)[obstacle] / dt, rate[obstacle], rtol=1e-4, atol=1e-6)
    assert not rate[~obstacle].any()


def test_environment_rows_follow_the_motion_of_a_servo_that_lags():
    """The table rows' ∂h/∂t is the servo's tracking error closing over the period, (1 − e^(−Δt/τ)) e / Δt
    through ∂h/∂q: checked against the motion MuJoCo's torque-limited servo makes. The elbow (joint 4) is
    started at its speed limit from rest; two periods later the servo is no longer torque-limited but still
    owes about 12 mrad. The rows predict the next period's change of every table and floor distance from the
    command and that debt; the command alone misses a good part of the motion."""
    from dataclasses import replace

    from vsrun.control.barriers.environment import servo_share

    world = World(SPEC.scene)
    world.reset(Q)
    u = np.zeros(ROBOT.nq)
    u[3] = ROBOT.qd_max[3]
    for _ in range(2):
        world.step(u, 10)
    q, q_ref = world.q, world.q_reference
    assert abs(q_ref[3] - q[3]) > 1e-2
    p = BarrierParams(fov_detect_px=1e4, env_detect_m=1.0)
    lagging = StepState(ROBOT, 1, 0.01)
    lagging.update_kinematics(0.0, q, q_ref)
    lagging.update_obstacles(np.full((1, 3), 5.0), RADII, np.zeros((1, 3)))  # far: no obstacle row
    h0, G, rate, kind = rows_of(lagging, p)
    env = kind == "environment"
    assert env.sum() >= 3
    np.testing.assert_allclose(rate[env], G[env] @ (q_ref - q) * servo_share(0.01, p.env_servo_s), rtol=1e-12)
    world.step(u, 10)
    after = StepState(ROBOT, 1, 0.01)
    after.update_kinematics(0.01, world.q)
    after.update_obstacles(np.full((1, 3), 5.0), RADII, np.zeros((1, 3)))
    h1 = rows_of(after, p)[0]
    assert h1.shape == h0.shape
    moved = (h1 - h0)[env] / 0.01
    with_lag, command_only = G[env] @ u + rate[env], G[env] @ u
    # what is left is the velocity loop's own transient and the links' coupling, which the model leaves out
    assert np.abs(moved - with_lag).max() < 0.25 * np.abs(moved - command_only).max()
    assert np.abs(moved - command_only).max() > 0.15 * np.abs(moved).max()
    off = rows_of(lagging, replace(p, env_servo_s=0.0))[2]  # the term off: the command alone
    assert not off[env].any()
    with pytest.raises(ConfigError, match="env_servo_s"):
        BarrierParams(env_servo_s=-0.01)


def test_capsule_box_distance_matches_brute_force():
    rng = np.random.default_rng(4)
    box = Box("b", np.array([0.5, 0.0, 0.2]), np.linalg.qr(rng.normal(size=(3, 3)))[0], np.array([0.2, 0.3, 0.1]))
    for _ in range(20):
        ends = rng.normal(size=(1, 2, 3)) * 0.4 + box.center
        d, n, p = capsule_box_distances(ends, np.array([0.02]), box)
        ts = np.linspace(0.0, 1.0, 2001)
        pts = ends[0, 0] + ts[:, None] * (ends[0, 1] - ends[0, 0])
        local = (pts - box.center) @ box.R
        outside = np.linalg.norm(np.maximum(np.abs(local) - box.half, 0.0), axis=1)
        if outside.min() < 1e-9:  # the axis goes through the box: a contact, distance ≤ −radius
            assert d[0] <= -0.02 + 1e-9
            continue
        assert d[0] == pytest.approx(outside.min() - 0.02, abs=1e-6)
        assert np.linalg.norm(n[0]) == pytest.approx(1.0)


def test_environment_is_read_from_the_scene():
    names = {b.name for b in BOXES}
    assert names == {"table", "floor"}
    floor = next(b for b in BOXES if b.name == "floor")
    d, n, _ = capsule_box_distances(np.array([[[0.0, 0.0, 0.3], [0.0, 0.0, 0.5]]]), np.array([0.05]), floor)
    assert d[0] == pytest.approx(0.25) and n[0] == pytest.approx([0.0, 0.0, 1.0])


def test_joint_bounds_respect_speed_and_position_limits():
    p = BarrierParams()
    lo, hi, vmax = -np.ones(3), np.ones(3), np.full(3, 2.0)
    lb, ub = np.zeros(3), np.zeros(3)
    joint_bounds(np.array([0.0, 0.98, 1.05]), lo, hi, vmax, p, lb, ub)
    np.testing.assert_allclose(ub, [2.0, 0.0, 0.0])  # 0.98 is at the margin; 1.05 is past the limit: stop
    np.testing.assert_allclose(lb, [-2.0, -2.0, -2.0])


def test_gamma_dt_above_one_is_refused():
    with pytest.raises(ConfigError, match="barriers.gamma"):
        BarrierParams(gamma=200.0).check_period(0.01)


def _controller(kind, *overrides):
    params = vsrun.compose_spec("case1", [f"controller={kind}", *overrides]).controller
    ctx = EPISODE.controller.ctx
    return make_controller(params, ControllerContext(
        n_features=ctx.n_features, n_kept=ctx.n_kept, partitioned=ctx.partitioned, q_posture=ctx.q_posture,
        q_min=ctx.q_min, q_max=ctx.q_max, qd_max=ctx.qd_max, dt=ctx.dt, camera=CAMERA, boxes=BOXES,
        n_obstacles=1, n_capsules=ctx.n_capsules, n_points=4))


def _servo_state(centers, v):
    s = state_at(Q, centers, v)
    fv = EPISODE.feature_set.evaluate(points=s.xy, depths=s.Z)
    s.L_hat, s.L1_hat = EPISODE.estimator.estimate(fv, s.xy, s.Z, None)
    s.s, s.s1 = fv.s, fv.s1
    s.s_des, s.s_des_dot = fv.s + 0.05, np.zeros_like(fv.s)
    s.s1_des, s.s1_des_dot = fv.s1 + 0.05, np.zeros_like(fv.s1)
    return s


@pytest.mark.parametrize("kind", ["qp", "extended"])
def test_barrier_qp_keeps_every_hard_row(kind):
    centers, v = near_elbow()
    centers = centers + np.array([[0.0, 0.025, 0.0]])  # d = 6.5 cm, 0.5 cm from d_s: the damper binds
    v = np.array([[0.0, -0.2, 0.0]])  # straight at the elbow, slower than the elbow can move away
    ctl = _controller(kind, "controller.barriers.accel_radps2=0")  # every command of the box: the rows alone
    s = _servo_state(centers, v)
    ctl.prepare(s)
    out = ctl.compute(s)
    assert not out.infeasible and out.active_barriers >= 1
    rows = ctl.program.barriers.rows
    G, h = np.zeros((rows.n, ROBOT.nq)), np.zeros(rows.n)
    rows.constraint(G, h)
    hard = rows.hard[: rows.n]
    assert not hard[ctl.program.barriers.span("fov")].any() and hard[ctl.program.barriers.span("obstacle")].all()
    assert (G[hard] @ out.qd <= h[hard] + 1e-7).all()
    assert (np.abs(out.qd) <= ROBOT.qd_max + 1e-9).all()
    # the damper row of the elbow: the distance rate n̂ᵀ(J_P q̇ − v_obs) ≥ −γ (d − d_s)
    d = s.pairs.surface[0, 3]
    rate = s.pairs.normal[0, 3] @ (s.pair_jacobian(0, 3) @ out.qd - v[0])
    assert rate >= -BarrierParams().gamma * (d - 0.06) - 1e-7


@pytest.mark.parametrize("kind", ["qp", "extended"])
def test_infeasible_step_keeps_the_table_and_relaxes_the_dampers_least(kind):
    """An obstacle at 3 m/s straight at the elbow, 4 cm away: no command within the speed limits keeps its
    damper, the QP is infeasible. The fallback solves the same rows: the table and floor rows (every capsule
    within 1 m here) hold exactly, every damper holds relaxed by one common δ > 0, and no command within the
    bounds needs less δ (2000 random commands of the box)."""
    from dataclasses import replace

    from vsrun.control.programs import KEPT_BARRIERS, RelaxedFallback

    centers, _ = near_elbow()
    v = np.array([[0.0, -3.0, 0.0]])
    base = _controller(kind)
    params = replace(base.params, barriers=replace(base.params.barriers, env_detect_m=1.0))
    ctl = make_controller(params, base.ctx)
    s = _servo_state(centers, v)
    ctl.prepare(s)
    out = ctl.compute(s)
    program, fallback = ctl.program, ctl.program.fallback
    assert out.infeasible and isinstance(fallback, RelaxedFallback) and KEPT_BARRIERS == ("environment",)
    rows, n = program.barriers.rows, program.barriers.rows.n
    env, obstacle = program.barriers.span("environment"), program.barriers.span("obstacle")
    assert env.stop - env.start >= 3 and obstacle.stop > obstacle.start  # both barriers are in the solved rows
    # the rows as solved: the program's (rows the bounds cannot keep alone already asked for their best)
    G, h = program.qp.G[:n, : ROBOT.nq], program.qp.h[:n]
    assert (rows.hard[env]).all() and (rows.hard[obstacle]).all()
    delta = fallback.delta
    assert delta > 0.0
    assert (G[env] @ out.qd <= h[env] + 1e-7).all()  # the table and the floor: kept exactly
    assert (G[obstacle] @ out.qd <= h[obstacle] + delta + 1e-7).all()  # the dampers: relaxed by δ, no more
    assert (np.abs(out.qd) <= ROBOT.qd_max + 1e-9).all()
    # δ is the least: any other command of the box that keeps the environment rows needs at least δ
    rng = np.random.default_rng(0)
    lb, ub = program.lb, program.ub
    for _ in range(2000):
        qd = rng.uniform(lb, ub)
        if (G[env] @ qd <= h[env]).all():
            assert (G[obstacle] @ qd - h[obstacle]).max() >= delta - 1e-7
    # the next state's true damper values: the step moved the elbow away from the obstacle
    after = state_at(Q + 0.01 * out.qd, centers + 0.01 * v, v)
    assert after.pairs.surface[0, 3] > s.pairs.surface[0, 3] - 3.0 * 0.01


def test_command_rate_narrows_the_bounds_to_what_the_servo_follows():
    """|q̇ − q̇_prev| ≤ a Δt within the joint bounds, never emptying them (a bound already crossed keeps the
    box a point on it); off at a = 0; 40 rad/s² by default; read from controller.barriers.accel_radps2."""
    from dataclasses import replace

    from vsrun.control.programs import CommandRate

    base = _controller("qp")
    assert base.params.barriers.accel_radps2 == 40.0
    lb, ub = -np.ones(ROBOT.nq), np.ones(ROBOT.nq)
    off = CommandRate(replace(base.params, barriers=replace(base.params.barriers, accel_radps2=0.0)), base.ctx)
    off.commanded(np.full(ROBOT.nq, 0.9))
    off.narrow(lb, ub)
    assert (lb == -1.0).all() and (ub == 1.0).all()
    params = replace(base.params, barriers=replace(base.params.barriers, accel_radps2=50.0))
    rate = CommandRate(params, base.ctx)
    prev = np.linspace(-1.0, 1.0, ROBOT.nq)
    prev[0] = 3.0  # above ub: the box shrinks to ub itself
    rate.commanded(prev)
    rate.narrow(lb, ub)
    assert (lb <= ub).all() and lb[0] == ub[0] == 1.0
    np.testing.assert_allclose(lb[1:], np.maximum(-1.0, prev[1:] - 0.5))
    np.testing.assert_allclose(ub[1:], np.minimum(1.0, prev[1:] + 0.5))
    rate.reset()
    assert not rate.previous.any()
    spec = vsrun.compose_spec("case1", ["controller=qp", "controller.barriers.accel_radps2=80"])
    assert spec.controller.barriers.accel_radps2 == 80.0


def test_evade_moves_the_closest_pair_apart_as_fast_as_allowed():
    """Without a rate limit the escape saturates a speed limit at once; with the default one (40 rad/s²) it
    starts from rest at a Δt per joint, and once nothing is within reach it comes to rest as fast as that rate
    allows, never in one step; at rest, it holds still."""
    centers, v = near_elbow()
    for overrides, bound in ((["controller.barriers.accel_radps2=0"], None), ([], 40.0 * 0.01)):
        ctl = _controller("evade", *overrides)
        s = _servo_state(centers, np.zeros((1, 3)))
        ctl.prepare(s)
        out = ctl.compute(s)
        assert not out.visual_task_active and not out.infeasible
        before = s.pairs.surface.min()
        after = state_at(Q + 1e-3 * out.qd, centers, np.zeros((1, 3))).pairs.surface.min()
        assert after > before
        if bound is None:
            assert np.isclose(np.abs(out.qd / ROBOT.qd_max).max(), 1.0, atol=1e-3)  # saturates a speed limit
        else:
            assert np.isclose(np.abs(out.qd).max(), bound, rtol=1e-6)  # the rate's first step from rest
        far = _servo_state(centers + 5.0, np.zeros((1, 3)))
        previous = np.abs(out.qd).max()
        for _ in range(3):
            ctl.prepare(far)
            qd = ctl.compute(far).qd.copy()
            if bound is not None and previous > 0.0:
                assert previous - bound - 1e-9 <= np.abs(qd).max() <= previous  # braking at the rate
            previous = np.abs(qd).max()
        assert not qd.any()  # nothing within reach: at rest (without a rate at once, with it within 3 steps)


# --- compiled kernels (vsrun.jit) against the numpy path, on the same states

def _filled(state, params):
    rows = barrier_set(params).fill(state)
    n = rows.n
    return n, {name: getattr(rows, name)[:n].copy() for name in ("value", "jacobian", "rate", "gain", "hard")}


def _kernel_states():
    rng = np.random.default_rng(11)
    centers, v = near_elbow()
    for _ in range(6):
        q = Q + rng.normal(scale=0.05, size=ROBOT.nq)
        yield state_at(q, centers + rng.normal(scale=0.03, size=(1, 3)), v + rng.normal(scale=0.1, size=(1, 3)))


@pytest.mark.parametrize("params", [BarrierParams(fov_detect_px=1e4, env_detect_m=1.0), BarrierParams(),
                                    BarrierParams(sp_age=1.0, sp_periods=1.0, sp_reaction_s=0.03, sp_accel_mps2=5.0,
                                                  sp_sigma=3.0)])
def test_barrier_row_kernels_equal_numpy(params):
    from vsrun import jit
    from vsrun.control.barriers import fov

    if jit.kernel_of(fov._fov_rows) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    for state in _kernel_states():
        n, got = _filled(state, params)
        with jit.disabled():
            n_ref, ref = _filled(state, params)
        assert n == n_ref
        for name, value in ref.items():
            np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=1e-12 * np.abs(value).max(initial=1.0))
        G, h = np.zeros((n, ROBOT.nq + 1)), np.zeros(n)
        G_ref, h_ref = np.zeros((n, ROBOT.nq + 1)), np.zeros(n)
        rows = barrier_set(params).fill(state)
        rows.constraint(G, h, slack=-1.0)
        with jit.disabled():
            rows.constraint(G_ref, h_ref, slack=-1.0)
        np.testing.assert_array_equal(G, G_ref)
        np.testing.assert_array_equal(h, h_ref)


def test_joint_bounds_and_relax_kernels_equal_numpy():
    from vsrun import jit
    from vsrun.control import programs
    from vsrun.control.programs import relax_unkeepable

    if jit.kernel_of(programs.relax_unkeepable) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(3)
    p = BarrierParams()
    for _ in range(50):
        q = rng.uniform(ROBOT.q_min - 0.1, ROBOT.q_max + 0.1)
        bounds, bounds_ref = np.zeros((2, ROBOT.nq)), np.zeros((2, ROBOT.nq))
        joint_bounds(q, ROBOT.q_min, ROBOT.q_max, ROBOT.qd_max, p, bounds[0], bounds[1])
        with jit.disabled():
            joint_bounds(q, ROBOT.q_min, ROBOT.q_max, ROBOT.qd_max, p, bounds_ref[0], bounds_ref[1])
        np.testing.assert_array_equal(bounds, bounds_ref)
        G = rng.normal(size=(6, ROBOT.nq + 1))[:, : ROBOT.nq]  # a column slice, as the QP passes it
        h = rng.normal(scale=3.0, size=6)
        hard = rng.random(6) < 0.7
        h_ref = h.copy()
        relaxed = relax_unkeepable(G, h, bounds[0], bounds[1], hard)
        with jit.disabled():
            assert relax_unkeepable(G, h_ref, bounds[0], bounds[1], hard) == relaxed
        np.testing.assert_allclose(h, h_ref, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("nu2", [0.0, 0.4, 1.0])
def test_qp_objective_kernel_equals_numpy(nu2):
    from vsrun import jit
    from vsrun.control.controllers import qp as qp_module

    if jit.kernel_of(qp_module.task_objective) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    centers, v = near_elbow()
    ctl = _controller("qp")
    s = _servo_state(centers, v)
    qp = ctl.program.qp
    ctl.objective(s, nu2)
    H, f = qp.H.copy(), qp.f.copy()
    with jit.disabled():
        ctl.objective(s, nu2)
    np.testing.assert_allclose(H, qp.H, rtol=1e-12, atol=1e-12 * np.abs(qp.H).max())
    np.testing.assert_allclose(f, qp.f, rtol=1e-12, atol=1e-12 * np.abs(qp.f).max())


@pytest.mark.parametrize("case", ["case1", "case2"])
def test_qp_case_studies_with_kernels_agree_with_numpy(case):
    """The tolerances of tests/test_jit.py (which runs ``paper`` and ``extended``), for ``qp``."""
    from vsrun import jit

    if not jit.ENABLED:
        pytest.skip("VSRUN_JIT=0: compares the compiled kernels with the numpy path")
    spec = vsrun.compose_spec(case, ["controller=qp", "record=off"])
    a = vsrun.run_episode(spec).metrics
    with jit.disabled():
        b = vsrun.run_episode(spec).metrics
    assert a["status"] == b["status"] and a["safety_violated"] == b["safety_violated"]
    assert a["qp_infeasible_steps"] == b["qp_infeasible_steps"]
    assert abs(a["min_distance_m"] - b["min_distance_m"]) < 1e-3
    for key in ("convergence_time_s", "relaxed_time_s", "resume_time_s"):
        if a.get(key) is not None or b.get(key) is not None:
            assert abs(a[key] - b[key]) <= 0.02 + 1e-9, key


def test_environment_rows_are_the_same_without_the_fixed_axis_shortcut(monkeypatch):
    """Skipping J_P of link 1 over the floor (n ∥ its fixed axis, RobotModel.capsule_fixed_axis) changes no
    row: the g·g test drops the same pairs, at q where link 1 is within reach of the floor."""
    rng = np.random.default_rng(12)
    params = BarrierParams(env_detect_m=1.0)
    for _ in range(6):
        state = state_at(Q + rng.normal(scale=0.3, size=ROBOT.nq), np.zeros((0, 3)), np.zeros((0, 3)))
        rows = barrier_set(params, without=("obstacle", "fov")).fill(state)
        got = rows.n, rows.value[: rows.n].copy(), rows.jacobian[: rows.n].copy()
        with monkeypatch.context() as m:
            m.setattr(ROBOT, "capsule_fixed_axis", (-1,) * len(ROBOT.capsule_radii))
            rows = barrier_set(params, without=("obstacle", "fov")).fill(state)
        assert got[0] == rows.n and rows.n > 0
        np.testing.assert_array_equal(got[1], rows.value[: rows.n])
        np.testing.assert_array_equal(got[2], rows.jacobian[: rows.n])


PLAIN = BarrierParams(sp_age=0.0, sp_periods=0.0, sp_reaction_s=0.0, sp_sigma=0.0, sp_retreat=0.0)  # ρ2 + margin


@pytest.mark.parametrize("jit_on", [True, False])
def test_separation_distance_grows_with_the_approach_speed_and_what_is_not_seen(jit_on):
    """d_s = ρ2 + margin + max(0, n̂ᵀ v_obs) T + ½ a T² + k (σ_p + σ_v T), T = age + n Δt + T_r (S_p, ISO/TS 15066):
    an approaching obstacle pushes h down by its speed × T, a receding one does not; with every sp_* term at 0 the
    rows are those of d_s = ρ2 + margin exactly."""
    from vsrun import jit

    centers, _ = near_elbow()
    ROBOT.update(Q)
    p = BarrierParams(sp_age=1.0, sp_periods=1.0, sp_reaction_s=0.03, sp_accel_mps2=4.0, sp_sigma=3.0,
                      sp_retreat=0.0)
    for sign in (1.0, -1.0):
        base = state_at(Q, centers, np.zeros((1, 3)))
        k = int(base.closest_capsule[0])
        v = sign * 0.8 * base.pairs.normal[0, k][None]  # along n̂ (obstacle → robot): approaching for sign > 0
        state = state_at(Q, centers, v)
        state.obstacle_age_s, state.obstacle_position_std, state.obstacle_speed_std = 0.05, 0.004, 0.1
        with jit.disabled() if not jit_on else contextlib.nullcontext():
            plain, *_ = rows_of(state, PLAIN)
            value, _, rate, kind = rows_of(state, p)
        obstacle = kind == "obstacle"
        T = 0.05 + 1.0 * 0.01 + 0.03
        extra = 0.5 * 4.0 * T * T + 3.0 * (0.004 + 0.1 * T)
        approach = np.maximum(0.0, -rate[obstacle]) * T
        np.testing.assert_allclose(plain[obstacle] - value[obstacle], extra + approach, rtol=1e-12, atol=1e-15)
        pair = int(np.flatnonzero(obstacle)[np.argmax(np.abs(rate[obstacle]))])
        assert np.isclose(approach[pair - np.flatnonzero(obstacle)[0]], 0.8 * T if sign > 0 else 0.0)
    zero = state_at(Q, centers, np.array([[0.2, 0.5, -0.1]]))
    value, _, _, kind = rows_of(zero, PLAIN)
    obstacle = kind == "obstacle"
    near = zero.pairs.surface[0][zero.pairs.surface[0] < PLAIN.detect_m]
    np.testing.assert_array_equal(value[obstacle], near - (0.05 + PLAIN.margin_m))  # d − (ρ2 + margin), exactly
    # the defaults under oracle sensing (no age, no deviation): T = one control period + the robot's 20 ms
    d = BarrierParams()
    assert (d.sp_age, d.sp_periods, d.sp_reaction_s, d.sp_accel_mps2, d.sp_sigma, d.sp_retreat) == (
        1.0, 1.0, 0.02, 0.0, 2.0, 1.0)
    default, _, rate, _ = rows_of(zero, replace(d, sp_retreat=0.0))
    np.testing.assert_allclose(value[obstacle] - default[obstacle], np.maximum(0.0, -rate[obstacle]) * 0.03,
                               rtol=1e-12, atol=1e-15)
    with pytest.raises(ConfigError, match="controller.barriers.sp_sigma must be >= 0"):
        BarrierParams(sp_sigma=-1.0)


def test_retreat_deficit_is_the_gap_an_obstacle_closes_faster_than_the_point_recedes():
    """Δ of :func:`retreat_deficit` = ∫ (|ρ̇| − v_r)₊ dt of the range ρ(t) from a straight obstacle path to the
    point (numerical quadrature over the path, in 3-D), with its limits: D − b for a point that cannot move,
    D (1 − v_r / v) head on, 0 once the point recedes as fast as the obstacle approaches."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        D, speed = rng.uniform(0.1, 0.4), rng.uniform(0.2, 2.0)
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)  # from the obstacle towards the point
        v = speed * (np.cos(rng.uniform(0.0, 1.4)) * n + np.sin(rng.uniform(0.0, 1.4)) * np.cross(n, [0, 0, 1.0])
                     / np.linalg.norm(np.cross(n, [0, 0, 1.0])))
        v *= speed / np.linalg.norm(v)
        approach = float(n @ v)
        t = np.linspace(0.0, 2.0 * D / speed, 200001)
        rho = np.linalg.norm(D * n[None] - t[:, None] * v[None], axis=1)
        for retreat in (0.0, 0.3 * approach, 0.8 * approach, approach, 1.5 * approach):
            closing = np.maximum(-np.diff(rho) - retreat * np.diff(t), 0.0).sum()
            assert np.isclose(retreat_deficit(D, speed, approach, retreat), closing, rtol=1e-4, atol=1e-7)
        b = D * np.linalg.norm(np.cross(n, v)) / speed
        assert np.isclose(retreat_deficit(D, speed, approach, 0.0), D - b)
    assert np.isclose(retreat_deficit(0.3, 1.0, 1.0, 0.25), 0.3 * 0.75)
    assert retreat_deficit(0.3, 1.0, 0.5, 0.5) == 0.0 and retreat_deficit(0.3, 1.0, -0.5, 0.0) == 0.0


def test_retreat_term_uses_the_most_the_joint_box_lets_the_pair_recede():
    """With ``sp_retreat`` each approaching pair's h is lowered by Δ(D, |v|, n̂ᵀv, v_r), v_r = Σ |n̂ᵀ J_P,i| q̇max_i:
    the distance rate of the real motion at the box's vertex sign(n̂ᵀ J_P) q̇max (finite differences of the
    kinematics); receding pairs are left as they are."""
    centers, _ = near_elbow()
    base = state_at(Q, centers, np.zeros((1, 3)))
    k = int(base.closest_capsule[0])
    v = 0.9 * base.pairs.normal[0, k] + np.array([0.0, 0.0, 0.3])  # approaching the elbow, and sideways
    for velocity, approaching in ((v[None], True), (-v[None], False)):
        state = state_at(Q, centers, velocity)
        off, G, rate, kind = rows_of(state, replace(PLAIN, sp_retreat=0.0))
        on = rows_of(state, replace(PLAIN, sp_retreat=0.5))[0]
        obstacle = np.flatnonzero(kind == "obstacle")
        near = np.flatnonzero(state.pairs.surface[0] < PLAIN.detect_m)
        assert len(near) == len(obstacle) > 1
        for row, capsule in zip(obstacle, near, strict=True):
            vertex = np.sign(G[row]) * ROBOT.qd_max
            eps = 1e-6
            moved = state_at(Q + eps * vertex, centers, velocity).pairs.surface[0, capsule]
            retreat = (moved - state.pairs.surface[0, capsule]) / eps
            assert np.isclose(retreat, np.abs(G[row]) @ ROBOT.qd_max, rtol=1e-3)
            want = retreat_deficit(state.pairs.surface[0, capsule] + RADII[0], np.linalg.norm(velocity), -rate[row],
                                   np.abs(G[row]) @ ROBOT.qd_max)
            assert np.isclose(off[row] - on[row], 0.5 * want, rtol=1e-9, atol=1e-15)
            if not approaching:
                assert off[row] == on[row]
        if approaching:
            assert (off - on)[obstacle].max() > 1e-3  # the links near the elbow recede slower than 0.9 m/s
