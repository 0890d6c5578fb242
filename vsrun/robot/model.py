"""Robot kinematics with Pinocchio, loaded from the one MJCF file that MuJoCo simulates.

:class:`RobotModel` is a mink-style "configuration": it wraps a Pinocchio model and data, and
:meth:`RobotModel.update` runs forward kinematics and the joint Jacobians once per control step; every
other method reads that cached data. The camera frame is the MJCF site ``camera`` (x right, y down,
z optical axis); its twist in its own frame is the LOCAL frame Jacobian (eq. 2's v_c). The collision
capsules are read from the compiled MuJoCo model of the same spec, so the proximity code (eqs. 20–22)
sees exactly the geometry that MuJoCo collides.

The camera mount offset (position of the camera in the flange frame) is applied to the MjSpec (body
``camera_mount``) and, identically, to the Pinocchio frames below that body.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from vsrun.errors import ModelError

__all__ = [
    "DEFAULT_MJCF", "CAMERA_SITE", "CAMERA_MOUNT", "Capsule", "capsule_table", "robot_spec", "load_robot",
    "skew", "copy_into", "RobotModel",
]

DEFAULT_MJCF = Path(str(files("vsrun.robot") / "assets" / "lwr4.xml"))
CAMERA_SITE = "camera"  # vision frame: x right, y down, z optical axis
CAMERA_MOUNT = "camera_mount"  # body whose position in the flange frame is the camera offset


def _offset(camera_offset: Sequence[float]) -> np.ndarray:
    offset = np.asarray(camera_offset, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise ModelError(f"camera offset must be 3 finite numbers, got {camera_offset!r}")
    return offset


def robot_spec(camera_offset: Sequence[float] = (0.0, 0.0, 0.0),
               path: str | Path | None = None) -> mujoco.MjSpec:
    """The robot's MjSpec with the camera mount placed at ``camera_offset`` in the flange frame."""
    path = Path(path) if path is not None else DEFAULT_MJCF
    if not path.is_file():
        raise ModelError(f"robot model not found: {path}")
    spec = mujoco.MjSpec.from_file(str(path))
    mount = spec.body(CAMERA_MOUNT)
    if mount is None:
        raise ModelError(f"{path}: no body {CAMERA_MOUNT!r}")
    mount.pos = _offset(camera_offset)
    return spec


def load_robot(camera_offset: Sequence[float] = (0.0, 0.0, 0.0),
               path: str | Path | None = None) -> RobotModel:
    """Load the arm for Pinocchio (kinematics) and MuJoCo (limits, capsules) from the same MJCF."""
    path = Path(path) if path is not None else DEFAULT_MJCF
    spec = robot_spec(camera_offset, path)
    file_mount_pos = np.array(mujoco.MjSpec.from_file(str(path)).body(CAMERA_MOUNT).pos, dtype=float)
    model = pin.buildModelFromMJCF(str(path))
    _move_camera_mount(model, _offset(camera_offset) - file_mount_pos)
    return RobotModel(model, spec.compile())


def _move_camera_mount(model: pin.Model, delta: np.ndarray) -> None:
    """Translate the camera mount body, and every frame fixed below it, by ``delta`` in its parent body frame.

    This is the Pinocchio twin of setting ``camera_mount.pos`` in the MjSpec: frames store placements
    relative to their parent joint, so the shift is conjugated by the parent body's placement.
    """
    mount = model.getFrameId(CAMERA_MOUNT, pin.BODY)
    if mount >= model.nframes:
        raise ModelError(f"Pinocchio model has no body frame {CAMERA_MOUNT!r}")
    parent = model.frames[mount].parentFrame
    while model.frames[parent].type != pin.BODY:
        parent = model.frames[parent].parentFrame
    body = model.frames[parent].placement
    shift = body * pin.SE3(np.eye(3), delta) * body.inverse()
    for fid in range(model.nframes):
        f = fid
        while f != 0 and f != mount:
            f = model.frames[f].parentFrame
        if f == mount:  # fid is the mount or fixed below it
            model.frames[fid].placement = shift * model.frames[fid].placement


@dataclass(frozen=True, slots=True)
class Capsule:
    """A capsule geom of the compiled MuJoCo model, in its body's frame."""

    name: str
    body: str
    radius: float
    ends: np.ndarray  # (2, 3), ordered along the chain (body z): end 1 is nearer the flange / lens


def capsule_table(mj_model: mujoco.MjModel) -> list[Capsule]:
    """Every capsule geom of ``mj_model``, in geom order."""
    table = []
    for g in range(mj_model.ngeom):
        if mj_model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            continue
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, mj_model.geom_quat[g])
        half = rot.reshape(3, 3)[:, 2] * mj_model.geom_size[g, 1]
        ends = np.stack([mj_model.geom_pos[g] - half, mj_model.geom_pos[g] + half])
        if ends[0, 2] > ends[1, 2]:  # order along the chain, not along MuJoCo's fromto
            ends = ends[::-1]
        table.append(Capsule(
            name=mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_GEOM, g),
            body=mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_BODY, mj_model.geom_bodyid[g]),
            radius=float(mj_model.geom_size[g, 0]),
            ends=ends,
        ))
    return table


def copy_into(value: np.ndarray, out: np.ndarray | None) -> np.ndarray:
    """``value`` written into the caller's buffer ``out`` (no allocation in the control loop), or a copy."""
    if out is None:
        return value.copy()
    out[...] = value
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the matrix of the cross product v × ·."""
    x, y, z = np.asarray(v, dtype=float).tolist()  # Python floats: building from numpy scalars costs 3x
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class RobotModel:
    """Pinocchio kinematics of the arm + the capsule geometry of its MuJoCo twin.

    Capsule ``k`` belongs to ``capsule_link[k]`` (1..7 = arm links, 8 = camera body); its two end
    points are ordered along the chain (end 1 is nearer the flange), so :meth:`link_direction` points
    towards the tip.
    """

    def __init__(self, model: pin.Model, mj_model: mujoco.MjModel) -> None:
        self.model = model
        self.data = model.createData()
        self.nq = model.nq
        if mj_model.nq != self.nq or mj_model.nu != self.nq:
            raise ModelError(f"MJCF has nq={mj_model.nq}, nu={mj_model.nu}; Pinocchio has nq={self.nq}")
        self.joint_names = [model.names[j] for j in range(1, model.njoints)]
        self.q_min = model.lowerPositionLimit.copy()
        self.q_max = model.upperPositionLimit.copy()
        # Speed limits live only in the MJCF actuators' ctrlrange (one table).
        qd_max = np.zeros(self.nq)
        for a in range(mj_model.nu):
            jnt = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, mj_model.actuator_trnid[a, 0])
            qd_max[self.joint_names.index(jnt)] = mj_model.actuator_ctrlrange[a, 1]
        if np.any(qd_max <= 0.0):
            raise ModelError("every joint needs a velocity actuator with a positive ctrlrange (speed limit)")
        self.qd_max = qd_max
        model.velocityLimit[:] = qd_max
        self.camera_frame = model.getFrameId(CAMERA_SITE)
        if self.camera_frame >= model.nframes:
            raise ModelError(f"Pinocchio model has no frame {CAMERA_SITE!r}")
        self._read_capsules(mj_model)
        self.q = np.zeros(self.nq)
        self._ends = np.zeros((len(self.capsule_names), 2, 3))
        self._camera_pose = np.eye(4)
        self.update(np.zeros(self.nq))

    def _read_capsules(self, mj_model: mujoco.MjModel) -> None:
        names, radii, links, frames, local = [], [], [], [], []
        for capsule in capsule_table(mj_model):
            fid = self.model.getFrameId(capsule.body, pin.BODY)
            if fid >= self.model.nframes:
                raise ModelError(f"capsule {capsule.name!r}: body {capsule.body!r} unknown to Pinocchio")
            names.append(capsule.name)
            radii.append(capsule.radius)
            links.append(self.nq + 1 if capsule.body == CAMERA_MOUNT else self.model.frames[fid].parentJoint)
            frames.append(fid)
            local.append(capsule.ends)
        self.capsule_names: list[str] = names
        self.capsule_radii = np.array(radii)
        self.capsule_link = np.array(links, dtype=np.int64)
        # plain ints: Pinocchio's containers reject numpy integer indices
        self._capsule_frame: list[int] = frames
        self._capsule_joint: list[int] = [self.model.frames[f].parentJoint for f in frames]
        self._capsule_local = np.array(local)  # (K, 2, 3) in the body frame
        # The same end points in homogeneous coordinates of the parent JOINT frame (body frames are fixed
        # to their joint): per step, one batched product with the joint placements gives every end.
        in_joint = np.array([self.model.frames[f].placement.homogeneous for f in frames]).reshape(-1, 4, 4)
        ends_h = np.concatenate([self._capsule_local, np.ones((len(frames), 2, 1))], axis=2)
        self._capsule_local_joint_h = np.matmul(ends_h, in_joint.transpose(0, 2, 1))  # (K, 2, 4)
        cam = self.model.frames[self.camera_frame]
        self._camera_joint = int(cam.parentJoint)
        self._camera_in_joint = cam.placement.homogeneous.copy()
        # the capsules' joints, as rows of the (njoints, 4, 4) placement stack of update()
        self._capsule_joint_rows = np.array(self._capsule_joint, dtype=np.int64)

    # ------------------------------------------------------------------ per-step kinematics
    def update(self, q: np.ndarray) -> None:
        """Forward kinematics, frame placements and joint Jacobians at ``q`` (once per control step)."""
        self.q[:] = q
        pin.computeJointJacobians(self.model, self.data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)
        # Every joint placement in one (njoints, 4, 4) array (one Python access per joint), then batched
        # products: the camera pose and all capsule ends without a Python loop over frames.
        H = np.array([M.homogeneous for M in self.data.oMi.tolist()])
        np.matmul(H[self._camera_joint], self._camera_in_joint, out=self._camera_pose)
        np.matmul(self._capsule_local_joint_h, H[self._capsule_joint_rows, :3].transpose(0, 2, 1), out=self._ends)

    def camera_pose(self) -> np.ndarray:
        """(4, 4) world pose of the vision frame (x right, y down, z optical axis)."""
        return self._camera_pose.copy()

    def camera_jacobian(self, out: np.ndarray | None = None) -> np.ndarray:
        """(6, nq) J with v_c = J q̇, v_c = (v, ω) of the camera expressed in the camera frame (eq. 2).

        This is Pinocchio's LOCAL frame Jacobian; LOCAL_WORLD_ALIGNED would express the twist in world axes.
        """
        J = pin.getFrameJacobian(self.model, self.data, self.camera_frame, pin.LOCAL)
        return copy_into(J, out)

    def capsules(self, out: np.ndarray | None = None) -> np.ndarray:
        """(K, 2, 3) world end points of every collision capsule (camera body included)."""
        return copy_into(self._ends, out)

    def point_jacobian(self, capsule_index: int, p_world: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray:
        """(3, nq) J_P of eq. (22): ṗ = J_P q̇ for the point ``p_world`` fixed to that capsule's body.

        From the body's joint Jacobian in the WORLD frame (the twist at the world origin).
        """
        # WORLD joint Jacobian: twist at the world origin (columns outside the joint's support are 0),
        # so ṗ = v_0 + ω × p = (J_v − [p]x J_ω) q̇.
        J = pin.getJointJacobian(self.model, self.data, self._capsule_joint[capsule_index], pin.WORLD)
        if out is None:
            out = np.empty((3, self.nq))
        np.subtract(J[:3], skew(p_world) @ J[3:], out=out)
        return out

    def link_direction(self, capsule_index: int) -> np.ndarray:
        """(3,) unit vector along the capsule, towards the tip of the chain."""
        d = self._ends[capsule_index, 1] - self._ends[capsule_index, 0]
        return d / np.linalg.norm(d)

    def joint_axis(self, capsule_index: int) -> np.ndarray:
        """(3,) unit world axis of the joint that moves this capsule's body."""
        jid = self._capsule_joint[capsule_index]
        # data.J is in the WORLD frame: the angular part of a revolute column is its world axis.
        axis = self.data.J[3:, self.model.joints[jid].idx_v]
        return axis / np.linalg.norm(axis)
