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


def test_tall_task_matches_pinv_of_product():
    # Stacked point features: L (8 x 6) full column rank, J (6 x 7) full row rank, L J rank 6.
    rng = np.random.default_rng(4)
    L, J, b = rng.normal(size=(8, 6)), rng.normal(size=(6, 7)), rng.normal(size=8)
    np.testing.assert_allclose(DampedPinv().solve_task(L, J, b), np.linalg.pinv(L @ J) @ b, atol=1e-9)
    L6 = rng.normal(size=(6, 6))
    np.testing.assert_allclose(DampedPinv().solve_task(L6, J, b[:6]), np.linalg.pinv(L6 @ J) @ b[:6], atol=1e-9)


def test_fast_linear_algebra_equals_numpy_linalg():
    """The wrapper-free gufuncs used in the control loop give numpy.linalg's results."""
    from vsrun.control import pinv as module

    rng = np.random.default_rng(7)
    for m in (1, 3, 6):
        A = rng.normal(size=(m, 7))
        gram = A @ A.T
        np.testing.assert_array_equal(module._eigvalsh(gram), np.linalg.eigvalsh(gram))
        for b in (rng.normal(size=m), rng.normal(size=(m, 2)), np.arange(m)):
            np.testing.assert_allclose(module._spd_solve(gram, b), np.linalg.solve(gram, b), rtol=1e-13, atol=1e-13)
