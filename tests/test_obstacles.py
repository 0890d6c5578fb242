from __future__ import annotations

import re

import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sim.obstacles import ObstacleSpec

WP = [[1.0, 0.0, 0.0, 0.0], [3.0, 2.0, 0.0, 0.0], [4.0, 2.0, 1.0, 0.0]]


def test_piecewise_linear_held_at_both_ends():
    o = ObstacleSpec(0.06, WP)
    np.testing.assert_allclose(o.position(0.0), [0, 0, 0])
    np.testing.assert_allclose(o.position(2.0), [1, 0, 0])
    np.testing.assert_allclose(o.position(3.5), [2, 0.5, 0])
    np.testing.assert_allclose(o.position(10.0), [2, 1, 0])
    np.testing.assert_allclose(o.velocity(0.5), 0.0)
    np.testing.assert_allclose(o.velocity(2.0), [1, 0, 0])
    np.testing.assert_allclose(o.velocity(3.5), [0, 1, 0])
    np.testing.assert_allclose(o.velocity(4.0), 0.0)
    # velocity is the derivative of position
    h = 1e-6
    for t in (1.5, 2.7, 3.2):
        fd = (o.position(t + h) - o.position(t - h)) / (2 * h)
        np.testing.assert_allclose(fd, o.velocity(t), atol=1e-6)


def test_single_waypoint_is_static():
    o = ObstacleSpec(0.05, [[0.0, 1.0, 2.0, 3.0]])
    np.testing.assert_allclose(o.position(5.0), [1, 2, 3])
    np.testing.assert_allclose(o.velocity(5.0), 0.0)


@pytest.mark.parametrize(("item", "message"), [
    ({"radius": 0.0, "waypoints": WP}, r"scenario.obstacles\[0\].radius: must be positive"),
    ({"radius": "big", "waypoints": WP}, r"scenario.obstacles\[0\].radius: must be a number"),
    ({"radius": 0.1, "waypoints": [WP[0], WP[1], [2.0, 0, 0, 0]]},
     r"scenario.obstacles\[0\].waypoints\[2\]: times must increase"),
    ({"radius": 0.1, "waypoints": [WP[0], [2.0, 0, 0]]},
     r"scenario.obstacles\[0\].waypoints\[1\]: must be 4"),
    ({"radius": 0.1, "waypoints": []}, r"scenario.obstacles\[0\].waypoints: at least one"),
])
def test_config_errors_name_the_bad_key(item, message):
    """The config builds an obstacle with its config path as ``key`` (vsrun.app.config.params_of)."""
    with pytest.raises(ConfigError, match=message):
        ObstacleSpec(**item, key="scenario.obstacles[0]")


# ---------------------------------------------------------------- human arm
from vsrun.sim.obstacles import HumanArmSpec, minimum_jerk  # noqa: E402

ARM = dict(shoulder=[0.5, -0.6, 0.9], rest=[0.5, -0.45, 0.45], goal=[0.5, -0.15, 0.65], t_start=1.0)


def test_minimum_jerk_profile():
    """s(0) = 0, s(1) = 1, s(½) = ½, zero speed at both ends, peak ds/dτ = 1.875 at mid-motion; ds/dτ is the
    derivative of s (central differences)."""
    assert minimum_jerk(0.0) == (0.0, 0.0) and minimum_jerk(1.0)[0] == 1.0 and minimum_jerk(1.0)[1] == 0.0
    assert np.isclose(minimum_jerk(0.5)[0], 0.5) and np.isclose(minimum_jerk(0.5)[1], 1.875)
    tau = np.linspace(0.01, 0.99, 99)
    h = 1e-6
    fd = [(minimum_jerk(x + h)[0] - minimum_jerk(x - h)[0]) / (2 * h) for x in tau]
    np.testing.assert_allclose(fd, [minimum_jerk(x)[1] for x in tau], atol=1e-6)
    assert max(minimum_jerk(x)[1] for x in tau) <= 1.875 + 1e-12
    assert minimum_jerk(-1.0) == (0.0, 0.0) and minimum_jerk(2.0) == (1.0, 0.0)


@pytest.mark.parametrize("peak", [0.5, 1.0, 2.0])
def test_arm_reaches_the_goal_and_back_at_its_peak_speed(peak):
    arm = HumanArmSpec(**ARM, peak_speed_mps=peak, hold_s=0.3)
    D = np.linalg.norm(np.subtract(ARM["goal"], ARM["rest"]))
    assert np.isclose(arm.reach_s, 1.875 * D / peak)
    t = np.linspace(0.0, arm.t_end + 1.0, 4001)
    wrist = np.array([arm.wrist(x)[0] for x in t])
    speed = np.array([np.linalg.norm(arm.wrist(x)[1]) for x in t])
    np.testing.assert_allclose(arm.wrist(0.5)[0], ARM["rest"])
    np.testing.assert_allclose(arm.wrist(arm.t_goal + 0.1)[0], ARM["goal"], atol=1e-12)
    np.testing.assert_allclose(arm.wrist(arm.t_end + 0.5)[0], ARM["rest"], atol=1e-12)
    assert np.isclose(speed.max(), peak, rtol=1e-3)
    # the velocity is the derivative of the position (both reaches, and the hold)
    fd = np.gradient(wrist, t, axis=0)
    np.testing.assert_allclose(fd[5:-5], [arm.wrist(x)[1] for x in t[5:-5]], atol=2e-2 * peak)


def test_arm_keeps_its_lengths_and_the_elbow_falls_towards_the_hint():
    arm = HumanArmSpec(**ARM)
    for t in np.linspace(0.0, arm.t_end, 50):
        S, E, W, H = arm.joints(t)
        np.testing.assert_allclose(np.linalg.norm([E - S, W - E, H - W], axis=1), arm.lengths, atol=1e-9)
        np.testing.assert_allclose(W, arm.wrist(t)[0])
        mid = 0.5 * (S + W)
        assert (E - mid) @ arm.elbow_hint >= -1e-9  # on the hint's side of the shoulder–wrist line
    seg = arm.segments(1.7)
    np.testing.assert_allclose(seg[1:, 0], seg[:-1, 1])  # a chain: each capsule starts where the last ends


@pytest.mark.parametrize("change, message", [
    (dict(goal=[0.5, 0.5, 0.6]), "leaves the arm's reach"),
    (dict(peak_speed_mps=2.5), "peak_speed_mps: must be in (0, 2]"),
    (dict(goal=ARM["rest"]), "goal and rest coincide"),
    (dict(lengths=[0.3, 0.28]), "lengths: must be 3 positive"),
    (dict(shoulder=[0.0, 1.0]), "shoulder: must be 3 finite"),
    (dict(elbow_hint=[0.0, 0.15, -0.45]), "elbow_hint: comes within 0.0° of the shoulder–wrist"),  # rest − shoulder
    (dict(elbow_hint=[0.0, 0.0, 0.0]), "elbow_hint: comes within nan°"),
])
def test_arm_errors(change, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        HumanArmSpec(**{**ARM, **change})


