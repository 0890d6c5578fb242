"""The dense QP of the barrier controllers: the compiled unconstrained shortcut against daqp."""

import numpy as np
import pytest

from vsrun import jit
from vsrun.control.solvers import qp as qp_module
from vsrun.control.solvers.qp import DenseQP


def random_qp(rng, n=8, rows=4, bound=1.0, slack=2.0):
    qp = DenseQP(n, 10)
    A = rng.normal(size=(6, n))
    qp.H[:] = 10.0 * A.T @ A + 1e-3 * np.eye(n)
    qp.f[:] = rng.normal(size=n)
    qp.lb[:], qp.ub[:] = -bound, bound
    qp.G[:rows] = rng.normal(size=(rows, n))
    x = -np.linalg.solve(qp.H, qp.f)
    # some rows cut the minimiser off; x = 0 keeps them all (a feasible QP)
    qp.h[:rows] = np.maximum(qp.G[:rows] @ x + rng.uniform(-1.0, slack, rows), 0.01)
    return qp


def solve_both(qp, rows):
    ok = qp.solve(rows)
    x, active = qp.x.copy(), qp.active_rows(rows)
    with jit.disabled():
        ok_ref = qp.solve(rows)
    return ok, x, active, ok_ref, qp.x.copy(), qp.active_rows(rows)


def test_unconstrained_shortcut_gives_daqps_solution():
    if jit.kernel_of(qp_module._unconstrained) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    rng = np.random.default_rng(2)
    taken = 0
    for trial in range(200):
        rows = trial % 5
        qp = random_qp(rng, rows=rows, bound=rng.choice([0.05, 1e3]))
        taken += qp_module._unconstrained.kernel(qp.H, qp.f, qp.G, qp._upper, qp._lower, rows).shape[0] > 0
        ok, x, active, ok_ref, x_ref, active_ref = solve_both(qp, rows)
        assert ok and ok_ref and active == active_ref
        np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12 * np.abs(x_ref).max())
    assert 20 < taken < 180  # both paths were exercised


def test_shortcut_declines_what_it_cannot_decide():
    if jit.kernel_of(qp_module._unconstrained) is None:
        pytest.skip("VSRUN_JIT=0: no compiled kernel in this process")
    qp = DenseQP(2, 1)
    qp.H[:] = [[1.0, 0.0], [0.0, -1.0]]  # not positive definite
    qp.lb[:], qp.ub[:] = -1.0, 1.0
    assert qp_module._unconstrained.kernel(qp.H, qp.f, qp.G, qp._upper, qp._lower, 0).shape == (0,)
    qp.H[:] = np.eye(2)
    qp.f[:] = [-3.0, 0.0]  # minimiser (3, 0), beyond the upper bound 1
    assert qp_module._unconstrained.kernel(qp.H, qp.f, qp.G, qp._upper, qp._lower, 0).shape == (0,)
    assert qp.solve(0) and qp.x == pytest.approx([1.0, 0.0])
    qp.f[:] = [-0.5, 0.0]
    qp.G[0], qp.h[0] = [1.0, 0.0], 0.25  # the row x0 ≤ 0.25 cuts the minimiser (0.5, 0) off
    assert qp_module._unconstrained.kernel(qp.H, qp.f, qp.G, qp._upper, qp._lower, 1).shape == (0,)
    assert qp.solve(1) and qp.x == pytest.approx([0.25, 0.0]) and qp.active_rows(1) == 1
    assert qp.solve(0) and qp.x == pytest.approx([0.5, 0.0]) and qp.active_rows(0) == 0


def test_infeasible_rows_are_reported():
    qp = DenseQP(2, 2)
    qp.H[:] = np.eye(2)
    qp.lb[:], qp.ub[:] = -1.0, 1.0
    qp.G[:2] = [[1.0, 0.0], [-1.0, 0.0]]
    qp.h[:2] = [-0.5, -0.5]  # x0 ≤ −0.5 and x0 ≥ 0.5
    assert not qp.solve(2)
