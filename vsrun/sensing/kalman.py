"""A linear Kalman filter for many points moving independently along each world axis.

Every coordinate of every tracked point has the same dynamics (constant velocity or constant acceleration,
driven by white noise), the same measurement instants and the same noise, so they share one covariance: the
filter keeps a state matrix X (n, 3P) (position, velocity[, acceleration] rows × coordinates) and one n × n
covariance. The discretised continuous white-noise acceleration and Wiener-process acceleration models
(Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to Tracking and Navigation*, 2001):

- cv: F = [[1, τ], [0, 1]], Q = q [[τ³/3, τ²/2], [τ²/2, τ]] (q: acceleration spectral density, m²/s³);
- ca: F = [[1, τ, τ²/2], [0, 1, τ], [0, 0, 1]], Q = q [[τ⁵/20, τ⁴/8, τ³/6], [τ⁴/8, τ³/3, τ²/2], [τ³/6, τ²/2, τ]]
  (q: jerk spectral density, m²/s⁵);

the position is measured (H = [1, 0, ...]) with variance r.
"""

from __future__ import annotations

import numpy as np

from vsrun.errors import ConfigError

__all__ = ["transition", "KalmanTrack"]


def transition(order: int, tau: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """F and Q of the cv (``order`` 2) or ca (``order`` 3) model over ``tau`` seconds."""
    if order == 2:
        F = np.array([[1.0, tau], [0.0, 1.0]])
        Q = q * np.array([[tau**3 / 3.0, tau**2 / 2.0], [tau**2 / 2.0, tau]])
    elif order == 3:
        F = np.array([[1.0, tau, tau**2 / 2.0], [0.0, 1.0, tau], [0.0, 0.0, 1.0]])
        Q = q * np.array([[tau**5 / 20.0, tau**4 / 8.0, tau**3 / 6.0], [tau**4 / 8.0, tau**3 / 3.0, tau**2 / 2.0],
                          [tau**3 / 6.0, tau**2 / 2.0, tau]])
    else:
        raise ConfigError(f"kalman: order must be 2 (cv) or 3 (ca), got {order}")
    return F, Q


class KalmanTrack:
    """The filter of ``n_points`` 3-D points; :meth:`start` first, then :meth:`update` in time order and
    :meth:`predict` (which leaves the filter as it is) at any later instant."""

    def __init__(self, n_points: int, model: str, process_noise: float, noise_var: float,
                 initial_speed_var: float) -> None:
        self.order = {"cv": 2, "ca": 3}[model]
        self.q, self.r, self.v0 = float(process_noise), float(noise_var), float(initial_speed_var)
        self.X = np.zeros((self.order, 3 * n_points))
        self.P = np.zeros((self.order, self.order))
        self.t = 0.0

    def start(self, t: float, z: np.ndarray) -> None:
        """Start at ``z`` (P, 3), measured at ``t``, at rest: velocity variance ``initial_speed_var``, and for ca
        an acceleration standard deviation of that speed's per 0.1 s."""
        self.X[:] = 0.0
        self.X[0] = np.ravel(z)
        self.P[:] = 0.0
        self.P[0, 0], self.P[1, 1] = self.r, self.v0
        if self.order == 3:
            self.P[2, 2] = self.v0 / 0.01
        self.t = float(t)

    def _propagate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        F, Q = transition(self.order, float(t) - self.t, self.q)
        return F @ self.X, F @ self.P @ F.T + Q

    def update(self, t: float, z: np.ndarray) -> None:
        """Predict to ``t`` (≥ the last update) and correct with the measured positions ``z`` (P, 3)."""
        if t < self.t:
            raise ValueError(f"kalman: update at {t} before the last one at {self.t}")
        X, P = self._propagate(t)
        S = P[0, 0] + self.r
        K = P[:, 0] / S  # (n,) the gain, one for every coordinate
        X += np.outer(K, np.ravel(z) - X[0])
        P -= np.outer(K, P[0])
        self.X, self.P, self.t = X, 0.5 * (P + P.T), float(t)

    def predict(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions (P, 3), velocities (P, 3) and the covariance (n, n) predicted to ``t`` (≥ the last update)."""
        X, P = self._propagate(max(float(t), self.t))
        return X[0].reshape(-1, 3), X[1].reshape(-1, 3), P
