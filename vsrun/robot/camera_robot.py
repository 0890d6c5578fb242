"""A free-flying, velocity-controlled 6-DOF camera (``robot=camera``, as ViSP's vpSimulatorCamera).

Same public interface as :class:`vsrun.robot.model.RobotModel`, with nq = 6 and
``q = (position, rotation vector)`` of the vision frame in the world.

What q̇ means here: the command ``qd`` is NOT dq/dt. It is the camera twist v_c = (v, ω) expressed in the
camera frame (eq. 2), so the "Jacobian" is the identity in that LOCAL sense, and the pose moves by the
SE(3) exponential, T(t + dt) = T(t) · exp(v_c dt), which is exact for a constant twist over the step.
The rotation vector stored in ``q`` is re-extracted with log3 after every step (angle in [0, π]).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vsrun import jit
from vsrun.robot.model import CAMERA_MOUNT, capsule_table, copy_into, copy_target, robot_spec, skew

__all__ = ["SPEED_LIMITS", "CameraRobot", "pose_to_q", "q_to_pose"]

# Speed limits of the free camera: linear (m/s) then angular (rad/s), the one table for robot=camera.
SPEED_LIMITS = (1.0, 1.0, 1.0, np.pi, np.pi, np.pi)
_IDENTITY6 = np.eye(6)


def q_to_pose(q: np.ndarray) -> np.ndarray:
    """(4, 4) world pose from ``q = (position, rotation vector)``."""
    T = np.eye(4)
    T[:3, :3] = pin.exp3(np.asarray(q[3:], dtype=float))
    T[:3, 3] = q[:3]
    return T


def pose_to_q(T: np.ndarray) -> np.ndarray:
    """``(position, rotation vector)`` of a (4, 4) pose."""
    return np.concatenate([T[:3, 3], pin.log3(T[:3, :3])])


def _pose_numpy(q, R, local, pose, ends):
    """The pose from ``q`` and R = exp3(q[3:]) (:func:`q_to_pose`), and the housing's ends ``local`` (2, 3) in
    the world: the reference of :func:`_pose`."""
    pose[:] = np.eye(4)
    pose[:3, :3] = R
    pose[:3, 3] = q[:3]
    ends[0] = local @ pose[:3, :3].T + pose[:3, 3]


@jit.kernel("void(float64[::1], float64[:, :], float64[:, ::1], float64[:, ::1], float64[:, :, ::1])",
            reference=_pose_numpy)
def _pose(q, R, local, pose, ends):
    """:func:`_pose_numpy` in loops (tests/test_camera_robot.py checks them equal)."""
    for i in range(3):
        for c in range(3):
            pose[i, c] = R[i, c]
        pose[i, 3] = q[i]
        pose[3, i] = 0.0
    pose[3, 3] = 1.0
    for e in range(local.shape[0]):
        for i in range(3):
            ends[0, e, i] = R[i, 0] * local[e, 0] + R[i, 1] * local[e, 1] + R[i, 2] * local[e, 2] + q[i]


def _camera_point_jacobian_numpy(pose, p, out):
    """The reference of :func:`_camera_point_jacobian`: out = [R | −[p − c]x R] for the pose (R, c)."""
    R, c = pose[:3, :3], pose[:3, 3]
    out[:, :3] = R
    out[:, 3:] = -skew(np.asarray(p) - c) @ R


@jit.kernel("void(float64[:, ::1], float64[::1], float64[:, ::1])", reference=_camera_point_jacobian_numpy)
def _camera_point_jacobian(pose, p, out):
    """:meth:`CameraRobot.point_jacobian` in loops (tests/test_camera_robot.py checks it equal)."""
    r0, r1, r2 = p[0] - pose[0, 3], p[1] - pose[1, 3], p[2] - pose[2, 3]
    for c in range(3):
        x, y, z = pose[0, c], pose[1, c], pose[2, c]
        out[0, c], out[1, c], out[2, c] = x, y, z
        # −[r]x R: column c is (R e_c) × r
        out[0, 3 + c] = y * r2 - z * r1
        out[1, 3 + c] = z * r0 - x * r2
        out[2, 3 + c] = x * r1 - y * r0


class CameraRobot:
    """Kinematics of the free camera; its only collision capsule is the camera body of the MJCF."""

    nq = 6
    joint_names = ["vx", "vy", "vz", "wx", "wy", "wz"]

    def __init__(self) -> None:
        self.q_min = np.full(6, -np.inf)
        self.q_max = np.full(6, np.inf)
        self.qd_max = np.array(SPEED_LIMITS)
        # The housing is the arm MJCF's camera body (zero offset): one geometry source.
        (housing,) = [c for c in capsule_table(robot_spec().compile()) if c.body == CAMERA_MOUNT]
        self._capsule_local = np.ascontiguousarray(housing.ends)  # end 1 nearer the lens
        self.capsule_names = [housing.name]
        self.capsule_radii = np.array([housing.radius])
        self.capsule_link = np.array([1], dtype=np.int64)
        self.capsule_fixed_axis = (-1,)  # the housing moves freely (RobotModel.capsule_fixed_axis)
        self.q = np.zeros(6)
        self._pose = np.eye(4)
        self._own_ends = np.zeros((1, 2, 3))
        self._ends = self._own_ends  # the last update's, as RobotModel's
        self.update(self.q)

    @staticmethod
    def integrate(q: np.ndarray, twist: np.ndarray, dt: float) -> np.ndarray:
        """Exact pose after applying the camera-frame twist ``(v, ω)`` for ``dt``: T · exp(twist dt)."""
        T = pin.SE3(q_to_pose(q)) * pin.exp6(pin.Motion(np.asarray(twist, dtype=float) * dt))
        return pose_to_q(T.homogeneous)

    def update(self, q: np.ndarray, J: np.ndarray | None = None, ends: np.ndarray | None = None) -> None:
        """The pose at ``q``; ``J`` and ``ends`` as for :meth:`RobotModel.update` (J is the identity)."""
        self.q[:] = q
        ends = self._own_ends if ends is None else ends
        if ends is not self._ends:
            self._ends = copy_target(ends, self._own_ends)
        if J is not None:
            J[...] = _IDENTITY6
        _pose(self.q, pin.exp3(self.q[3:]), self._capsule_local, self._pose, self._ends)

    def camera_pose(self, out: np.ndarray | None = None) -> np.ndarray:
        return copy_into(self._pose, out)

    def camera_jacobian(self, out: np.ndarray | None = None) -> np.ndarray:
        """Identity: q̇ is the camera twist itself (see the module docstring)."""
        return copy_into(_IDENTITY6, out)

    def capsules(self, out: np.ndarray | None = None) -> np.ndarray:
        return copy_into(self._ends, out)

    def point_jacobian(self, capsule_index: int, p_world: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray:
        """(3, 6) J_P of eq. (22): ṗ = R v + (R ω) × (p − c) for a point fixed to the camera."""
        if out is None:
            out = np.empty((3, 6))
        point_jacobian = _camera_point_jacobian if out.shape == (3, 6) else _camera_point_jacobian_numpy
        point_jacobian(self._pose, p_world, out)
        return out

    def link_direction(self, capsule_index: int) -> np.ndarray:
        """The housing's axis towards the lens: the optical axis."""
        return self._pose[:3, 2].copy()

    def joint_axis(self, capsule_index: int) -> np.ndarray:
        """There is no joint; by convention the camera x axis (the axis that tilts the optical axis)."""
        return self._pose[:3, 0].copy()
