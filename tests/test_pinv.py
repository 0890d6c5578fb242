import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vsrun.control.pinv import DampedPinv


@settings(max_examples=50)
@given(st.integers(1, 6), st.integers(0, 10_000))
def test_exact_away_from_singularities(m, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(m, 7))
    if np.linalg.svd(A, compute_uv=False).min() < 0.1:
        return
    b = rng.normal(size=m)
    np.testing.assert_allclose(DampedPinv().solve(A, b), np.linalg.pinv(A) @ b, rtol=1e-9, atol=1e-12)


def test_bounded_at_singularity():
    A = np.array([[1.0, 0, 0, 0], [1.0, 1e-9, 0, 0]])
    x = DampedPinv(eps=0.02, lambda_max=0.05).solve(A, np.array([0.0, 1.0]))
    assert np.all(np.isfinite(x)) and np.linalg.norm(x) < 100.0
    assert np.linalg.norm(np.linalg.pinv(A) @ np.array([0.0, 1.0])) > 1e6


def test_multiple_right_hand_sides():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(3, 7))
    B = rng.normal(size=(3, 2))
    np.testing.assert_allclose(DampedPinv().solve(A, B), np.linalg.pinv(A) @ B, atol=1e-10)
