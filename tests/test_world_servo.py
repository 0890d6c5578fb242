"""World's velocity interface in one mj_step call per control period (integrating servos, issue 7) is the
same law as the per-substep Python loop it replaced: τ = kv (q̇_cmd − q̇) + k_p kv (q_ref − q)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

import vsrun.sim.scene as scene_module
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
