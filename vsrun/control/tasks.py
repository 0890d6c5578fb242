"""Tasks of the control step: each is a Jacobian A and a commanded velocity b (A q̇ = b wanted).

- full feature task: A = L̂J, b = ṡ* + Γ (s* − s) (eq. 25, both partitions);
- kept feature task: A = L̂1J, b = ṡ1* + γ1 (s1* − s1) (eq. 25, kept partition);
- posture: A = I, b = k_p (q_posture − q) (lowest priority);
- joint-limit avoidance: a push away from each limit within a band (a velocity, no Jacobian).
"""

from __future__ import annotations

import numpy as np

from vsrun import jit

__all__ = ["feature_command", "feature_command_numpy", "posture_velocity", "joint_limit_velocity"]


def feature_command_numpy(s: np.ndarray, s_des: np.ndarray, s_des_dot: np.ndarray, gain: np.ndarray | float,
                          out: np.ndarray) -> None:
    """ṡ* + γ (s* − s) into ``out`` in numpy (the reference of :func:`_feature_command_into`)."""
    np.subtract(s_des, s, out=out)
    out *= gain
    out += s_des_dot


@jit.kernel("void(float64[:], float64[:], float64[:], float64[:], float64[::1])", reference=feature_command_numpy)
def _feature_command_into(s, s_des, s_des_dot, gain, out):
    """:func:`feature_command` into ``out`` in one loop (numpy needs three calls)."""
    for i in range(out.shape[0]):
        out[i] = s_des_dot[i] + gain[i] * (s_des[i] - s[i])


def feature_command(s: np.ndarray, s_des: np.ndarray, s_des_dot: np.ndarray, gain: np.ndarray | float,
                    out: np.ndarray | None = None) -> np.ndarray:
    """ṡ_com = ṡ* + γ (s* − s), eq. (25); ``gain`` per row or scalar; into ``out`` if given."""
    if out is None:
        return s_des_dot + gain * (s_des - s)
    _feature_command_into(s, s_des, s_des_dot, gain, out)
    return out


def posture_velocity(q: np.ndarray, q_posture: np.ndarray, gain: float) -> np.ndarray:
    """k_p (q_posture − q)."""
    return gain * (q_posture - q)


def joint_limit_velocity(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, gain: float, band: float) -> np.ndarray:
    """A push away from each limit closer than ``band`` (rad), growing linearly to ``gain`` (rad/s) at the
    limit; zero elsewhere and when ``gain`` is 0."""
    out = np.zeros(q.shape[0])
    if gain <= 0.0:
        return out
    out += np.clip((band - (q - q_min)) / band, 0.0, 1.0)
    out -= np.clip((band - (q_max - q)) / band, 0.0, 1.0)
    out *= gain
    return out
