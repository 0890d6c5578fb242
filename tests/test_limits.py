from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vsrun.robot.limits import enforce_position_limits, scale_to_speed_limits

QD_MAX = np.radians([110, 110, 128, 128, 204, 184, 184])
vec = st.lists(st.floats(-20.0, 20.0), min_size=7, max_size=7).map(np.array)


@settings(max_examples=200, deadline=None)
@given(vec)
def test_speed_scaling_preserves_direction_and_respects_limits(qd):
    out = scale_to_speed_limits(qd, QD_MAX)
    assert np.all(np.abs(out) <= QD_MAX * (1 + 1e-12))
    if np.all(np.abs(qd) <= QD_MAX):
        np.testing.assert_array_equal(out, qd)
    else:
        scale = out @ qd / (qd @ qd)
        np.testing.assert_allclose(out, scale * qd, atol=1e-12)  # same direction
        assert np.isclose(np.max(np.abs(out) / QD_MAX), 1.0)  # the tightest joint sits at its limit


def test_speed_scaling_out_buffer():
    qd = 2 * QD_MAX
    buf = np.empty(7)
    assert scale_to_speed_limits(qd, QD_MAX, out=buf) is buf
    np.testing.assert_allclose(buf, QD_MAX)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.2, 1.2), min_size=7, max_size=7).map(np.array), vec,
       st.floats(1e-4, 0.1))
def test_no_command_carries_a_joint_past_its_limit(q, qd, dt):
    q_max = np.ones(7)
    out = enforce_position_limits(q, qd, -q_max, q_max, dt)
    nxt = q + out * dt
    inside = np.abs(q) <= 1.0
    assert np.all(np.abs(nxt[inside]) <= 1.0 + 1e-12)
    # a joint already outside is never pushed further out, nor kicked back
    assert np.all(np.abs(nxt[~inside]) <= np.abs(q[~inside]) + 1e-12)
    assert np.all(np.abs(out) <= np.abs(qd) + 1e-12)
    assert np.all(out * qd >= 0.0)


def test_position_limits_reject_non_positive_dt():
    with pytest.raises(ValueError):
        enforce_position_limits(np.zeros(7), np.zeros(7), -np.ones(7), np.ones(7), 0.0)
