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


# --- the compiled kernel (vsrun.jit) against the numpy reference methods: 1e-12 relative


def _random_task(rng, m, n, sigma_min=None):
    U, _ = np.linalg.qr(rng.normal(size=(m, m)))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    s = np.sort(rng.uniform(0.2, 3.0, size=m))[::-1]
    if sigma_min is not None:
        s[-1] = sigma_min
    return (U * s) @ V[:m]


def test_task_kernel_equals_numpy_inside_and_outside_the_damping_band():
    """solve_task and solve_task_null (eqs. 27 and 24-26) through pinv._task.kernel against numpy: 1e-12."""
    import pytest

    from vsrun import jit
    from vsrun.control import pinv as pinv_mod

    if jit.kernel_of(pinv_mod._task) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    p = DampedPinv()
    rng = np.random.default_rng(11)
    for m, n in ((3, 7), (4, 7), (6, 7), (6, 6)):
        for sigma_min in (None, 0.004, 0.0025, 0.0):
            A = _random_task(rng, m, n, sigma_min)  # = L J with J = [I 0] ...
            J = np.linalg.qr(rng.normal(size=(n, n)))[0][:6] if n > 6 else np.eye(6)
            L = A @ np.linalg.pinv(J)  # ... and a random orthonormal J: L J = A
            b, q = rng.normal(size=m), rng.normal(size=n)
            x, xn = p.solve_task(L, J, b), p.solve_task_null(L, J, b, q)
            out = np.empty(n)
            assert p.solve_task(L, J, b, out=out) is out
            with jit.disabled():
                ref, refn = p.solve_task(L, J, b), p.solve_task_null(L, J, b, q)
            np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
            np.testing.assert_array_equal(out, x)
            np.testing.assert_allclose(xn, refn, rtol=1e-12, atol=1e-12 * np.abs(refn).max())


def test_null_space_part_is_the_projection():
    rng = np.random.default_rng(12)
    L, J = rng.normal(size=(3, 6)), rng.normal(size=(6, 7))
    b, q = rng.normal(size=3), rng.normal(size=7)
    A = L @ J
    Ap = np.linalg.pinv(A)
    np.testing.assert_allclose(DampedPinv().solve_task_null(L, J, b, q), Ap @ b + (np.eye(7) - Ap @ A) @ q, atol=1e-10)


def test_scaled_task_solve_is_the_solution_times_the_scale():
    """solve_task(..., scale=s) writes s · (L J)⁺ b exactly (eq. 24's 1 − ν2 weight), compiled and numpy."""
    import contextlib

    from vsrun import jit

    p = DampedPinv()
    rng = np.random.default_rng(13)
    for _ in range(50):
        L, J, b = rng.normal(size=(6, 6)), rng.normal(size=(6, 7)), rng.normal(size=6)
        s = float(rng.uniform(0.0, 1.0))
        for ctx in (jit.disabled(), contextlib.nullcontext()):
            with ctx:
                x = p.solve_task(L, J, b)
                out = np.empty(7)
                assert p.solve_task(L, J, b, out=out, scale=s) is out
                np.testing.assert_array_equal(out, x * s)
                np.testing.assert_array_equal(p.solve_task(L, J, b, scale=s), x * s)
