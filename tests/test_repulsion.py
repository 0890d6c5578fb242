import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vsrun.safety.repulsion import RepulsionParams, joint_repulsion, pivot_direction, repulsive_velocity

vec3 = arrays(np.float64, 3, elements=st.floats(-1, 1))


def unit(v):
    return v / np.linalg.norm(v)


def test_eq21_magnitude_and_direction():
    D = unit(np.array([1.0, 2.0, -0.5]))
    V = repulsive_velocity(0.4, D, RepulsionParams(v_max=5.0))
    np.testing.assert_allclose(V, 0.4 * 5.0 * D)


def test_eq22_is_transpose():
    J = np.arange(21.0).reshape(3, 7)
    V = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(joint_repulsion(J, V), J.T @ V)


@given(vec3, vec3)
def test_pivot_is_perpendicular_to_path(d, v):
    if np.linalg.norm(d) < 1e-3 or np.linalg.norm(v) < 0.1:
        return
    D = unit(d)
    out = pivot_direction(D, v, 0.05)
    assert abs(np.linalg.norm(out) - 1.0) < 1e-9
    if not np.allclose(out, D):
        assert abs(out @ unit(v)) < 1e-9
        assert out @ D > 0.0  # still moves away from the obstacle


def test_pivot_falls_back_when_still_or_head_on():
    D = np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(pivot_direction(D, np.zeros(3), 0.05), D)
    np.testing.assert_allclose(pivot_direction(D, np.array([-0.5, 0.0, 0.0]), 0.05), D)
