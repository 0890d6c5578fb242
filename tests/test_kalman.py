"""KalmanTrack: consistent on the motion its model describes (normalised errors average 1), exact on the
motion it cannot get wrong, and the shared covariance is the one of a per-coordinate filter."""

from __future__ import annotations

import numpy as np
import pytest

from vsrun.errors import ConfigError
from vsrun.sensing.kalman import KalmanTrack, transition


@pytest.mark.parametrize("model, order, q", [("cv", 2, 5.0), ("ca", 3, 200.0)])
def test_filter_is_consistent_on_its_own_model(model, order, q):
    """Truth drawn from the model (x' = F x + w, w ~ N(0, Q)) and measured with noise r: the normalised squared
    position and velocity errors average 1 over many coordinates and steps (NEES)."""
    rng = np.random.default_rng(0)
    n, dt, r = 400, 1.0 / 30.0, 0.01**2
    F, Q = transition(order, dt, q)
    C = np.linalg.cholesky(Q)
    kf = KalmanTrack(n, model, q, r, 1.0)
    x = np.zeros((order, 3 * n))
    x[1] = rng.normal(size=3 * n)  # speeds of the initial velocity variance (1)
    if order == 3:
        x[2] = rng.normal(scale=10.0, size=3 * n)
    kf.start(0.0, (x[0] + rng.normal(scale=0.01, size=3 * n)).reshape(n, 3))
    nees_p, nees_v = [], []
    for k in range(1, 120):
        x = F @ x + C @ rng.normal(size=(order, 3 * n))
        kf.update(k * dt, (x[0] + rng.normal(scale=0.01, size=3 * n)).reshape(n, 3))
        p, v, P = kf.predict(k * dt + 0.05)  # predicted 50 ms ahead, against the truth there
        F_ahead, Q_ahead = transition(order, 0.05, q)
        ahead = F_ahead @ x + np.linalg.cholesky(Q_ahead) @ rng.normal(size=(order, 3 * n))
        if k > 20:
            nees_p.append(np.mean((p.ravel() - ahead[0]) ** 2) / P[0, 0])
            nees_v.append(np.mean((v.ravel() - ahead[1]) ** 2) / P[1, 1])
    assert 0.9 < np.mean(nees_p) < 1.1
    assert 0.9 < np.mean(nees_v) < 1.1


def test_constant_velocity_is_tracked_exactly_without_noise():
    kf = KalmanTrack(2, "cv", 1.0, 1e-12, 1.0)
    v = np.array([[0.5, -0.2, 0.1], [0.0, 1.0, 0.0]])
    kf.start(0.0, np.zeros((2, 3)))
    for k in range(1, 60):
        kf.update(k / 30.0, v * k / 30.0)
    p, vel, P = kf.predict(2.1)
    np.testing.assert_allclose(vel, v, atol=1e-6)
    np.testing.assert_allclose(p, v * 2.1, atol=1e-6)
    assert P[0, 0] > 0 and np.allclose(P, P.T)


def test_predict_leaves_the_filter_and_update_refuses_the_past():
    kf = KalmanTrack(1, "ca", 10.0, 1e-4, 1.0)
    kf.start(0.0, np.ones((1, 3)))
    kf.update(0.1, np.ones((1, 3)) * 1.1)
    X, P = kf.X.copy(), kf.P.copy()
    kf.predict(0.5)
    np.testing.assert_array_equal(kf.X, X)
    np.testing.assert_array_equal(kf.P, P)
    with pytest.raises(ValueError, match="before the last one"):
        kf.update(0.05, np.ones((1, 3)))
    with pytest.raises(ConfigError, match="order must be 2"):
        transition(4, 0.1, 1.0)


def test_transition_discretises_the_continuous_model():
    """Q = ∫ e^{Aτ} G q Gᵀ e^{Aᵀτ} dτ over the step (numerical quadrature) and F = e^{A τ}."""
    from scipy.integrate import simpson
    from scipy.linalg import expm

    for order in (2, 3):
        A = np.diag(np.ones(order - 1), 1)
        G = np.zeros((order, 1))
        G[-1] = 1.0
        tau, q = 0.07, 3.0
        F, Q = transition(order, tau, q)
        np.testing.assert_allclose(F, expm(A * tau), atol=1e-14)
        s = np.linspace(0.0, tau, 101)
        integrand = np.array([expm(A * x) @ G @ G.T @ expm(A * x).T * q for x in s])
        np.testing.assert_allclose(Q, simpson(integrand, x=s, axis=0), rtol=1e-7, atol=1e-16)
