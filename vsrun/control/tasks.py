"""Tasks of the control step: each gives its error as the velocity that corrects it, b (A q̇ = b wanted),
its Jacobian A and its weight in a weighted sum (the QP controllers' objective).

- :class:`FeatureTask`, full: A = L̂J, b = ṡ* + Γ (s* − s) (eq. 25, both partitions); kept: A = L̂1J,
  b = ṡ1* + γ1 (s1* − s1) (eq. 25, kept partition);
- :class:`PostureTask`: A = I, b = k_p (q_posture − q) (lowest priority);
- velocity terms, without a Jacobian of their own: :class:`JointLimitPush`, a push away from each limit
  within a band, and :class:`Repulsion`, q̇_rep of eqs. (21)–(22).

A task's ``command`` is a buffer reused every step: read it, or copy it, before the next.
"""

from __future__ import annotations

import numpy as np

from vsrun import jit
from vsrun.control.state import StepState
from vsrun.safety.repulsion import RepulsionParams, joint_repulsion, repulsive_velocity

__all__ = ["FeatureTask", "PostureTask", "JointLimitPush", "Repulsion", "feature_command", "feature_command_numpy",
           "posture_velocity", "joint_limit_velocity"]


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


class FeatureTask:
    """A feature task of eq. (25): the full feature vector, or (``kept``) its kept partition s1, at gain Γ
    (one value per row) and weight ``weight``."""

    def __init__(self, gain: np.ndarray, kept: bool, weight: float = 1.0) -> None:
        self.gain, self.kept, self.weight = gain, kept, weight
        self._b = np.empty(gain.shape[0])
        self._command = jit.bind(_feature_command_into)  # the step state's features, this task's gain and b

    def interaction(self, state: StepState) -> np.ndarray:
        """L̂ (or L̂1) of eq. (29): the task's Jacobian is this times the camera Jacobian J."""
        return state.L1_hat if self.kept else state.L_hat

    def jacobian(self, state: StepState) -> np.ndarray:
        """A = L̂J (or L̂1J)."""
        return self.interaction(state) @ state.J

    def command(self, state: StepState) -> np.ndarray:
        """b = ṡ* + Γ (s* − s) (eq. 25)."""
        b = self._b
        if self.kept:
            self._command.call(state.s1, state.s1_des, state.s1_des_dot, self.gain, b)
        else:
            self._command.call(state.s, state.s_des, state.s_des_dot, self.gain, b)
        return b


class PostureTask:
    """A = I, b = k_p (q_posture − q), at weight ``weight``; off (``active`` False) when k_p is 0."""

    def __init__(self, q_posture: np.ndarray, gain: float, weight: float = 1.0) -> None:
        self.q_posture, self.gain, self.weight = q_posture, gain, weight
        self.active = gain > 0.0

    def command(self, state: StepState) -> np.ndarray:
        return posture_velocity(state.q, self.q_posture, self.gain)


class JointLimitPush:
    """:func:`joint_limit_velocity` at the step's q; a read-only zero when ``gain`` is 0 (``active`` False)."""

    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, gain: float, band: float) -> None:
        self.q_min, self.q_max, self.gain, self.band = q_min, q_max, gain, band
        self.active = gain > 0.0
        self._none = np.zeros(q_min.shape[0])
        self._none.flags.writeable = False

    def command(self, state: StepState) -> np.ndarray:
        if not self.active:
            return self._none
        return joint_limit_velocity(state.q, self.q_min, self.q_max, self.gain, self.band)


class Repulsion:
    """q̇_rep = Σ_i J_Pᵢᵀ V_rep,i over the repelling obstacles (eqs. 21–22) of ``state.interaction``."""

    def __init__(self, params: RepulsionParams, nq: int) -> None:
        self.params = params
        self._q_rep = np.empty(nq)

    def command(self, state: StepState) -> np.ndarray:
        it = state.interaction
        q_rep = self._q_rep
        q_rep[:] = 0.0
        for i in it.repels.nonzero()[0].tolist():
            q_rep += joint_repulsion(state.closest_jacobian(i), repulsive_velocity(
                float(it.nu1[i]), state.D[i], self.params, state.obstacle_velocity[i]))
        return q_rep
