"""World's velocity interface in one mj_step call per control period (integrating servos, issue 7) is the
same law as the per-substep Python loop it replaced: τ = kv (q̇_cmd − q̇) + k_p kv (q_ref − q)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

import vsrun.sim.scene as scene_module
from vsrun import jit
from vsrun.robot.limits import enforce_position_limits, scale_to_speed_limits
from vsrun.robot.model import robot_spec
from vsrun.sim import world as world_mod
from vsrun.sim.obstacles import ObstacleSpec
from vsrun.sim.scene import SceneSpec
from vsrun.sim.world import POSITION_GAIN, World

CONF = Path(__file__).resolve().parents[1] / "conf"
ARM = yaml.safe_load((CONF / "robot" / "lwr4.yaml").read_text())
Q_INIT = np.array(ARM["q_init"])
SUBSTEPS = 10


def _velocity_actuator_spec(*args, **kwargs) -> mujoco.MjSpec:
    """The arm with plain velocity actuators force = kv (ctrl − q̇) (the MJCF before issue 7)."""
    spec = robot_spec(*args, **kwargs)
    for a in spec.actuators:
        kv = -a.biasprm[2]
        a.dyntype = mujoco.mjtDyn.mjDYN_NONE
        a.gainprm[0] = kv
        a.biasprm[:3] = [0.0, 0.0, -kv]
        a.actearly = False
    return spec


def _profile(k: int, qd_max: np.ndarray) -> np.ndarray:
    t = k * SUBSTEPS * 1e-3
    return 0.6 * qd_max * np.sin(2 * np.pi * 0.5 * t + np.arange(7)) * np.cos(np.arange(7))


def test_mjcf_servo_gains_are_the_documented_ones():
    model = World(SceneSpec()).model
    kp, kv = model.actuator_gainprm[:, 0], -model.actuator_biasprm[:, 2]
    np.testing.assert_allclose(kp / kv, POSITION_GAIN)
    assert np.all(model.actuator_dyntype == mujoco.mjtDyn.mjDYN_INTEGRATOR) and np.all(model.actuator_actearly)


def _pair(monkeypatch) -> tuple[World, World]:
    obstacles = [ObstacleSpec(0.06, [[0.0, 0.16, -0.5, 0.68], [1.0, 0.16, 0.5, 0.68]])]
    fast = World(SceneSpec(obstacles=obstacles))
    with monkeypatch.context() as m:
        m.setattr(scene_module, "robot_spec", _velocity_actuator_spec)
        loop = World(SceneSpec(obstacles=obstacles))
    assert loop.model.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_NONE  # the legacy path really runs
    fast.reset(Q_INIT)
    loop.reset(Q_INIT)
    return fast, loop


def test_one_call_per_period_equals_the_per_substep_loop(monkeypatch):
    fast, loop = _pair(monkeypatch)
    worst = 0.0
    for k in range(200):
        qd = _profile(k, fast.qd_max)
        np.testing.assert_array_equal(fast.step(qd, SUBSTEPS), loop.step(qd, SUBSTEPS))
        worst = max(worst, float(np.abs(fast.q - loop.q).max()), float(np.abs(fast.qd - loop.qd).max()))
        np.testing.assert_allclose(fast.q_reference, loop.q_reference, atol=1e-12)
        np.testing.assert_allclose(fast.obstacle_centers(), loop.obstacle_centers(), atol=1e-12)
        np.testing.assert_allclose(fast.camera_pose(), loop.camera_pose(), atol=1e-9)
    assert fast.time == pytest.approx(loop.time)
    assert worst < 1e-9  # same law, same integrator: floating-point rounding only


def test_saturated_commands_track_at_least_as_well(monkeypatch):
    """At the speed and position limits the legacy loop also clamped the corrected command
    q̇_cmd + k_p (q_ref − q) to the speed limit (ctrlrange), which slows its catch-up after a saturated
    transient; the servo clamps only the command. Worst lag: smaller; median lag: within 5 %."""
    fast, loop = _pair(monkeypatch)
    err_fast, err_loop = [], []
    for k in range(200):
        qd = 3.0 * _profile(k, fast.qd_max)
        qd[1] = 2.0  # into joint 2's upper limit
        np.testing.assert_allclose(fast.step(qd, SUBSTEPS), loop.step(qd, SUBSTEPS), atol=1e-9)
        np.testing.assert_allclose(fast.q_reference, loop.q_reference, atol=1e-10)
        err_fast.append(np.abs(fast.q - fast.q_reference).max())
        err_loop.append(np.abs(loop.q - loop.q_reference).max())
    assert max(err_fast) <= max(err_loop) + 1e-9
    assert np.median(err_fast) <= 1.05 * np.median(err_loop)  # measured: 3.21 vs 3.18 mrad
    assert fast.q[1] <= fast.q_max[1] + 1e-3


def test_obstacle_placement_equals_the_waypoint_trajectories():
    obstacles = [ObstacleSpec(0.06, [[3.0, 0.16, -0.9, 0.822], [8.0, 0.16, 0.9, 0.822]]),
                 ObstacleSpec(0.05, [[0.0, 0.1, 0.2, 0.3]]),
                 ObstacleSpec(0.05, [[0, 0, 0, 0], [1, 1, 2, 3], [2, 0, 5, 1]])]
    world = World(SceneSpec(obstacles=obstacles))
    tables = world_mod._obstacle_tables(obstacles)
    reference = np.empty((3, 3))
    for t in np.concatenate([np.linspace(-1.0, 10.0, 1001), [0.0, 1.0, 2.0, 3.0, 8.0]]):
        world._place_obstacles(float(t))
        np.testing.assert_allclose(world.obstacle_centers(), [o.position(t) for o in obstacles], atol=1e-15)
        world_mod.place_obstacles(*tables, float(t), reference)  # the numpy reference, bit for bit
        np.testing.assert_array_equal(world.obstacle_centers(), reference)
        np.testing.assert_array_equal(world.data.mocap_pos[world._obstacle_mocap], reference)


def test_split_period_is_mj_step_bit_for_bit():
    """World's period (mj_step2, mj_step of the other substeps, mj_step1 of the new state) gives mj_step's
    state exactly, with the contacts and poses of the new state current (also at 1 substep), through
    step() and advance() alike."""
    world = World(SceneSpec())
    world.reset(Q_INIT)
    model, gain = world.model, world._servo_gain
    ref = mujoco.MjData(model)
    mujoco.mj_copyData(ref, model, world.data)
    for k in range(120):
        n = 1 if k % 7 == 0 else SUBSTEPS
        qd = _profile(k, world.qd_max) if k < 40 else np.zeros(7)
        qd[1] = -world.qd_max[1] if k >= 40 else qd[1]  # the shoulder brings the camera down onto the table
        q_ref = world.q_reference
        limited = enforce_position_limits(q_ref, scale_to_speed_limits(qd, world.qd_max), world.q_min, world.q_max,
                                          n * world.dt)
        world_mod.servo_inputs(limited, gain, n * world.dt, q_ref, ref.ctrl, ref.act[:7])  # as World sets them
        if k % 2:  # the control loop's call: the contact count, no copy of the command
            contacts = world.advance(qd, n)
        else:
            np.testing.assert_array_equal(world.step(qd, n), limited)
            contacts = world.n_contacts
        mujoco.mj_step(model, ref, nstep=n)
        for field in ("time", "qpos", "qvel", "act", "qacc_warmstart"):
            np.testing.assert_array_equal(getattr(world.data, field), getattr(ref, field), err_msg=field)
        check = mujoco.MjData(model)
        mujoco.mj_copyData(check, model, ref)
        mujoco.mj_forward(model, check)
        assert world.n_contacts == check.ncon == contacts
        np.testing.assert_array_equal(world.camera_pose()[:3, 3], check.site_xpos[world._camera_site])
    assert world.n_contacts > 0  # the contact branch was exercised


def test_servo_command_kernel_equals_its_reference():
    """The compiled servo inputs (velocity interface, then ctrl, activation, q_ref) equal the numpy path
    (vsrun.robot.limits then servo_inputs) bit for bit; a non-finite command is refused."""
    kernel = jit.kernel_of(world_mod._servo_command)
    if kernel is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(5)
    q_min, q_max, qd_max, gain = -np.full(7, 2.0), np.full(7, 2.0), np.linspace(1.0, 2.0, 7), np.full(7, 50.0)
    limits = np.stack([qd_max, q_min, q_max, gain])
    for _ in range(200):
        cmd = rng.normal(scale=rng.choice([0.1, 1.0, 5.0]), size=7)
        q_ref = rng.uniform(-2.05, 2.05, size=7)
        period = float(rng.choice([0.001, 0.01]))
        ref_q, ref_ctrl, ref_act = q_ref.copy(), np.empty(7), np.empty(7)
        qd = enforce_position_limits(ref_q, scale_to_speed_limits(cmd, qd_max), q_min, q_max, period)
        world_mod.servo_inputs(qd, gain, period, ref_q, ref_ctrl, ref_act)
        out, ctrl, act = np.empty(7), np.empty(7), np.empty(7)
        assert kernel(cmd, limits, q_ref, period, out, ctrl, act)
        for got, want in ((out, qd), (ctrl, ref_ctrl), (act, ref_act), (q_ref, ref_q)):
            np.testing.assert_array_equal(got, want)
    before = q_ref.copy()
    assert not kernel(np.array([0.0, np.nan, 0, 0, 0, 0, 0]), limits, q_ref, 0.01, out, ctrl, act)
    np.testing.assert_array_equal(q_ref, before)
