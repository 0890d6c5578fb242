"""Pixel noise through the features' Jacobian, and the tolerance it implies."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.vision.camera import point_interaction_matrix
from vsrun.vision.features import FEATURE_SET_NAMES, get_feature_set
from vsrun.vision.noise import NOISE_FACTOR, feature_covariance, noise_tolerance, points_jacobian

XY = np.array([[-0.31, -0.2], [0.3, -0.15], [0.22, 0.25], [-0.24, 0.17]])
Z = 1.0 / (XY @ [0.15, -0.2] + 4.05)  # on a tilted plane: tc_region fits the plane through the corners


@pytest.mark.parametrize("name", FEATURE_SET_NAMES)
def test_points_jacobian_obeys_the_chain_rule(name):
    """J = ∂s/∂points times the point rows of eq. (3) is the interaction matrix: J L_p = L."""
    fs = get_feature_set(name).referenced(points=XY * 0.9, depths=Z)
    J = points_jacobian(fs, XY, Z)
    L = fs.evaluate(points=XY, depths=Z).L
    assert np.allclose(J @ point_interaction_matrix(XY, Z), L, rtol=1e-6, atol=1e-7)


def test_points_jacobian_of_points_is_the_identity():
    assert np.allclose(points_jacobian(get_feature_set("points"), XY, Z), np.eye(8), atol=1e-8)


def test_covariance_matches_sampled_noise():
    """Σ_s = J Σ_p Jᵀ against the sample covariance of the features of noisy points (first order: small σ)."""
    fs = get_feature_set("s_prime")
    sigma = (1e-4, 2e-4)
    cov = feature_covariance(points_jacobian(fs, XY, Z), sigma)
    rng = np.random.default_rng(1)
    samples = np.array([fs.evaluate(points=XY + rng.normal(size=XY.shape) * sigma, depths=Z).s for _ in range(4000)])
    sample_cov = np.cov(samples.T)
    assert np.allclose(np.diag(cov), np.diag(sample_cov), rtol=0.1)
    assert noise_tolerance(1e-3, cov) == pytest.approx(np.sqrt(1e-6 + NOISE_FACTOR * np.trace(cov)))
    assert noise_tolerance(1e-3, np.zeros((6, 6))) == 1e-3
