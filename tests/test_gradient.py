"""Gradient planner of the desired variance: sign from the analytic distance sensitivity, bounds, ν2."""

from __future__ import annotations

import numpy as np
import pytest
from test_fuzzy import make_context

from vsrun.errors import PlannerError
from vsrun.planning.gradient import GradientPlanner
from vsrun.planning.variance import VarianceBounds

GAMMA = 3.0


def reference_sensitivity(ctx) -> float:
    """γ Dᵀ J_P (L1J)⁺ e_var with numpy's SVD pinv (the planner uses a damped k×k solve)."""
    e = np.zeros_like(ctx.s1_des)
    idx = list(ctx.variance_index)
    e[idx] = ctx.s1_des[idx]
    return GAMMA * float(ctx.D @ ctx.J_P @ np.linalg.pinv(ctx.L1J) @ e)


def relative_rate(planner, ctx) -> float:
    res = planner.update(ctx)
    i = ctx.variance_index[0]
    assert np.array_equal(res.s1_des[:2], ctx.s1_des[:2])  # centroid held
    return float(res.s1_des_dot[i] / res.s1_des[i])


@pytest.fixture
def planner() -> GradientPlanner:
    return GradientPlanner(gamma=GAMMA)


@pytest.mark.parametrize("seed", range(20))
def test_sign_matches_sensitivity_and_increases_distance(planner, seed):
    rng = np.random.default_rng(100 + seed)
    ctx = make_context(
        lever=rng.normal(scale=0.05, size=3), to_obstacle=rng.normal(scale=0.1, size=3), seed=seed
    )
    g = reference_sensitivity(ctx)
    assert planner.sensitivity(ctx) == pytest.approx(g, rel=1e-4, abs=1e-9)
    r = relative_rate(planner, ctx)
    if abs(g) <= planner.sensitivity_min:
        assert r == 0.0
    else:
        assert np.sign(r) == np.sign(g)
        assert r * g > 0.0  # first-order change of the distance rate, g·δ, is positive


def test_obstacle_above_and_retraction_lowers_the_link_retracts(planner):
    # Fig. 2 "-": the gradient planner reaches the fuzzy planner's decision from the kinematics alone.
    assert relative_rate(planner, make_context()) == pytest.approx(-planner.rate_max)
    assert relative_rate(planner, make_context(to_obstacle=(0, 0, -0.09))) == pytest.approx(planner.rate_max)


def test_rate_ramps_and_saturates(planner):
    # Lever (m per unit relative decrease) -> |g| = γ |lever| for D along the lever (obstacle above).
    for lever, expected in [(0.001, 0.0), (0.01, (0.03 - 0.005) / 0.045), (0.05, 1.0)]:
        r = relative_rate(planner, make_context(lever=(0, 0, -lever)))
        assert -r / planner.rate_max == pytest.approx(expected, rel=1e-3, abs=1e-9)


@pytest.mark.parametrize("situation", [{"nu2": 0.0}, {"lever": (0.0, 0.0, 0.0)}, {"lever": (0.04, 0.0, 0.0)}])
def test_zero_without_interaction_or_lever(planner, situation):
    ctx = make_context(**situation)
    res = planner.update(ctx)
    np.testing.assert_array_equal(res.s1_des, ctx.s1_des)
    np.testing.assert_array_equal(res.s1_des_dot, 0.0)


def test_scaled_by_nu2(planner):
    assert relative_rate(planner, make_context(nu2=0.25)) == pytest.approx(-0.25 * planner.rate_max)


def test_bounds(planner):
    below = dict(to_obstacle=(0.0, 0.0, -0.09))  # asks for an increase (approach)
    assert relative_rate(planner, make_context(fov_margin_px=5.0, **below)) == 0.0
    assert relative_rate(planner, make_context(camera_depth=0.11, **below)) == 0.0
    assert relative_rate(planner, make_context(camera_depth=0.7)) == 0.0  # asks for a decrease beyond z_max
    assert relative_rate(planner, make_context(camera_depth=0.11)) < 0.0  # retracting from z_min is fine
    wide = GradientPlanner(gamma=GAMMA, bounds=VarianceBounds(fov_min_px=0.0, z_min=0.05, z_max=1.0))
    assert relative_rate(wide, make_context(camera_depth=0.7)) < 0.0


def test_two_variance_features_keep_ratio(planner):
    ctx = make_context(variance_index=(2, 3))
    ctx.s1_des[2:] = (0.5, 0.1)
    res = planner.update(ctx)
    assert res.s1_des[2] / res.s1_des[3] == pytest.approx(5.0, rel=1e-12)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"gamma": 0.0}, "gamma, rate_max and damping must be > 0"),
        ({"sensitivity_min": 0.1, "sensitivity_sat": 0.05}, "need 0 <= sensitivity_min < sensitivity_sat"),
    ],
)
def test_invalid_parameters(kwargs, message):
    with pytest.raises(PlannerError, match=message):
        GradientPlanner(**kwargs)


def test_invalid_bounds():
    with pytest.raises(PlannerError, match="z_max: must be > z_min"):
        VarianceBounds(z_min=0.5, z_max=0.4)
