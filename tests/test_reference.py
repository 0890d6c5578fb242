import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vsrun.errors import ConfigError
from vsrun.planning.reference import FeatureReference

START, GOAL = np.array([0.1, -0.2, 0.5]), np.array([0.0, 0.0, 0.6])


def sample(ref, t):
    s, sd = np.empty(3), np.empty(3)
    ref.at(t, s, sd)
    return s, sd


@given(st.floats(0.0, 2.5))
def test_rate_is_the_derivative(t):
    ref, h = FeatureReference(START, GOAL, 2.0), 1e-6
    (sp, _), (sm, _) = sample(ref, t + h), sample(ref, max(t - h, 0.0))
    _, sd = sample(ref, t)
    if h < t < 2.0 - h:
        np.testing.assert_allclose(sd, (sp - sm) / (2 * h), atol=1e-6)


def test_end_points_and_step():
    ref = FeatureReference(START, GOAL, 2.0)
    np.testing.assert_allclose(sample(ref, 0.0)[0], START)
    np.testing.assert_allclose(sample(ref, 0.0)[1], 0.0)
    np.testing.assert_allclose(sample(ref, 3.0)[0], GOAL)
    step = FeatureReference(START, GOAL, 0.0)
    np.testing.assert_allclose(sample(step, 0.0)[0], GOAL)
    with pytest.raises(ConfigError, match="task.ramp_s"):
        FeatureReference(START, GOAL, -1.0)


def test_return_to_nominal_kernel_equals_numpy():
    """The compiled Euler step of the return to the nominal kept features (vsrun.jit) against numpy."""
    from vsrun import jit
    from vsrun.planning import reference

    if jit.kernel_of(reference.return_to_nominal) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(5)
    for k in (3, 4):
        s1_nom, s1_nom_dot = rng.normal(size=k), rng.normal(size=k)
        a = rng.normal(size=k)
        b = a.copy()
        a_dot, b_dot = np.empty(k), np.empty(k)
        for _ in range(50):
            reference.return_to_nominal(a, a_dot, s1_nom, s1_nom_dot, 3.0, 0.01)
            with jit.disabled():
                reference.return_to_nominal(b, b_dot, s1_nom, s1_nom_dot, 3.0, 0.01)
            np.testing.assert_allclose(a, b, rtol=1e-12)
            np.testing.assert_allclose(a_dot, b_dot, rtol=1e-12, atol=1e-15)
            b[:], b_dot[:] = a, a_dot  # both continue from the same state
