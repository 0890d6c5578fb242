import numpy as np
import pytest

from vsrun import jit
from vsrun.control import tasks
from vsrun.control.tasks import feature_command, joint_limit_velocity


def test_feature_command_is_eq25_with_or_without_buffer():
    rng = np.random.default_rng(0)
    s, s_des, s_dot = rng.normal(size=(3, 6))
    gain = np.array([3.0, 3.0, 3.0, 2.0, 2.0, 2.0])
    expected = s_dot + gain * (s_des - s)
    np.testing.assert_array_equal(feature_command(s, s_des, s_dot, gain), expected)
    out = np.empty(6)
    assert feature_command(s, s_des, s_dot, gain, out=out) is out
    np.testing.assert_allclose(out, expected, rtol=1e-15)
    np.testing.assert_array_equal(feature_command(s, s_des, s_dot, 3.0, out=np.empty(6)), s_dot + 3.0 * (s_des - s))


def test_command_kernel_equals_numpy():
    if jit.kernel_of(tasks._feature_command_into) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(1)
    for n in (3, 4, 6, 8):
        s, s_des, s_dot, gain = rng.normal(size=(4, n))
        a, b = np.empty(n), np.empty(n)
        feature_command(s, s_des[::-1].copy()[::-1], s_dot, gain, out=a)  # a strided view goes through too
        with jit.disabled():
            feature_command(s, s_des, s_dot, gain, out=b)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_joint_limit_push_inside_the_band_only():
    q_min, q_max = -np.ones(3), np.ones(3)
    push = joint_limit_velocity(np.array([-0.9, 0.0, 0.95]), q_min, q_max, gain=2.0, band=0.2)
    np.testing.assert_allclose(push, [2.0 * 0.5, 0.0, -2.0 * 0.75])
    assert not joint_limit_velocity(np.zeros(3), q_min, q_max, gain=0.0, band=0.2).any()
