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

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from vsrun import jit
from vsrun.errors import ModelError

__all__ = [
    "DEFAULT_MJCF", "CAMERA_SITE", "CAMERA_MOUNT", "Capsule", "capsule_table", "robot_spec", "load_robot",
    "skew", "copy_into", "copy_target", "RobotModel",
]

DEFAULT_MJCF = Path(str(files("vsrun.robot") / "assets" / "lwr4.xml"))
CAMERA_SITE = "camera"  # vision frame: x right, y down, z optical axis
CAMERA_MOUNT = "camera_mount"  # body whose position in the flange frame is the camera offset


def _offset(camera_offset: Sequence[float]) -> np.ndarray:
    offset = np.asarray(camera_offset, dtype=float)
    if offset.shape != (3,) or not np.all(np.isfinite(offset)):
        raise ModelError(f"camera offset must be 3 finite numbers, got {camera_offset!r}")
    return offset


def _model_file(path: str | Path | None) -> Path:
    """``path`` (default: the shipped LWR 4 MJCF), which must be a file."""
    path = Path(path) if path is not None else DEFAULT_MJCF
    if not path.is_file():
        raise ModelError(f"robot model not found: {path}")
    return path


def robot_spec(camera_offset: Sequence[float] = (0.0, 0.0, 0.0),
               path: str | Path | None = None) -> mujoco.MjSpec:
    """The robot's MjSpec with the camera mount placed at ``camera_offset`` in the flange frame.

    The file places body ``camera_mount`` at the flange (pose of the flange in the last link); the offset is
    added in that frame, so that a model whose flange is not its last link's origin needs no extra body.
    """
    path = _model_file(path)
    spec = mujoco.MjSpec.from_file(str(path))
    mount = spec.body(CAMERA_MOUNT)
    if mount is None:
        raise ModelError(f"{path}: no body {CAMERA_MOUNT!r}")
    mount.pos = np.asarray(mount.pos, dtype=float) + _mount_shift(mount, _offset(camera_offset))
    return spec


def _mount_shift(mount: mujoco.MjsBody, offset: np.ndarray) -> np.ndarray:
    """``offset`` (flange frame) in the frame of the mount's parent body."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(mount.quat, dtype=float) / np.linalg.norm(mount.quat))
    return rot.reshape(3, 3) @ offset


def load_robot(camera_offset: Sequence[float] = (0.0, 0.0, 0.0),
               path: str | Path | None = None) -> RobotModel:
    """Load the arm for Pinocchio (kinematics) and MuJoCo (limits, capsules) from the same MJCF."""
    path = _model_file(path)
    offset = tuple(float(v) for v in _offset(camera_offset))
    model, mj_model = _built(str(path.resolve()), offset, path.stat().st_mtime_ns)
    return RobotModel(pin.Model(model), mj_model)  # RobotModel sets the Pinocchio model's speed limits


@functools.lru_cache(maxsize=16)
def _built(path: str, camera_offset: tuple[float, ...], mtime_ns: int) -> tuple[pin.Model, mujoco.MjModel]:
    """The two models of :func:`load_robot`, built once per file, version and mount offset in a process: a
    sweep builds every job's robot again, from models RobotModel only reads."""
    spec = robot_spec(camera_offset, path)
    model = pin.buildModelFromMJCF(path)
    _move_camera_mount(model, _mount_shift(mujoco.MjSpec.from_file(path).body(CAMERA_MOUNT), np.array(camera_offset)))
    return model, spec.compile()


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
    ends: np.ndarray  # (2, 3), ordered along the chain: end 1 is nearer the flange / lens


def capsule_table(mj_model: mujoco.MjModel) -> list[Capsule]:
    """Every capsule geom of ``mj_model``, in geom order. A capsule's ends are in the order of its MJCF
    ``fromto``, which a model file runs towards the tip of the chain (the compiled geom's +z axis points from
    the second point to the first)."""
    table = []
    for g in range(mj_model.ngeom):
        if mj_model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE:
            continue
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, mj_model.geom_quat[g])
        half = rot.reshape(3, 3)[:, 2] * mj_model.geom_size[g, 1]
        ends = np.stack([mj_model.geom_pos[g] + half, mj_model.geom_pos[g] - half])  # fromto order: see above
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


def copy_target(buffer: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``buffer``, checked to be a C-contiguous float64 array shaped like ``like`` (kernels write into it)."""
    if not (jit.plain(buffer) and buffer.shape == like.shape):
        raise ValueError(f"need a C-contiguous float64 buffer of shape {like.shape}")
    return buffer


def skew(v: np.ndarray) -> np.ndarray:
    """[v]x, the matrix of the cross product v × ·."""
    x, y, z = np.asarray(v, dtype=float).tolist()  # Python floats: building from numpy scalars costs 3x
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _kinematics_numpy(robot, placements, J_world_T, joint_rows, support, local_ends, camera_in_joint, pose, ends, J):
    """The reference of :func:`_kinematics` (``robot``: the :class:`RobotModel`): batched products with the
    joint placements as (njoints, 4, 4) matrices; the camera Jacobian from Pinocchio."""
    H = np.zeros((placements.shape[0], 4, 4))
    H[:, :3, :3] = placements[:, :9].reshape(-1, 3, 3).transpose(0, 2, 1)  # column-major rotations
    H[:, :3, 3] = placements[:, 9:]
    H[:, 3, 3] = 1.0
    np.matmul(H[joint_rows[-1]], camera_in_joint, out=pose)
    np.matmul(robot._capsule_local_joint_h, H[joint_rows[:-1], :3].transpose(0, 2, 1), out=ends)
    # LOCAL frame Jacobian; LOCAL_WORLD_ALIGNED would express the twist in world axes
    J[...] = pin.getFrameJacobian(robot.model, robot.data, robot.camera_frame, pin.LOCAL)


@jit.kernel("void(float64[:, ::1], float64[:, ::1], int64[::1], boolean[:, ::1], float64[:, :, ::1], "
            "float64[:, ::1], float64[:, ::1], float64[:, :, ::1], float64[:, ::1])", reference=_kinematics_numpy,
            context=True)
def _kinematics(placements, J_world_T, joint_rows, support, local_ends, camera_in_joint, pose, ends, J):
    """:func:`_kinematics_numpy` in loops (tests/test_robot_model.py checks it equal): from the joint
    placements (rows of 9 column-major rotation entries, then the translation) and the WORLD joint Jacobian
    (transposed), the capsule ends, the camera pose and its LOCAL Jacobian. Row K of ``joint_rows`` and
    ``support`` is the camera's."""
    K = local_ends.shape[0]
    for k in range(K):
        j = joint_rows[k]
        for e in range(2):
            x, y, z = local_ends[k, e, 0], local_ends[k, e, 1], local_ends[k, e, 2]
            for i in range(3):
                ends[k, e, i] = (placements[j, i] * x + placements[j, 3 + i] * y + placements[j, 6 + i] * z
                                 + placements[j, 9 + i])
    j = joint_rows[K]
    for i in range(3):
        for c in range(4):
            pose[i, c] = (placements[j, i] * camera_in_joint[0, c] + placements[j, 3 + i] * camera_in_joint[1, c]
                          + placements[j, 6 + i] * camera_in_joint[2, c])
        pose[i, 3] += placements[j, 9 + i]
    pose[3, 0], pose[3, 1], pose[3, 2], pose[3, 3] = 0.0, 0.0, 0.0, 1.0
    p0, p1, p2 = pose[0, 3], pose[1, 3], pose[2, 3]
    for c in range(J.shape[1]):
        if not support[K, c]:
            for r in range(6):
                J[r, c] = 0.0
            continue
        w0, w1, w2 = J_world_T[c, 3], J_world_T[c, 4], J_world_T[c, 5]
        # velocity of the camera origin (v_0 + ω × p), then both parts in camera axes (Rᵀ)
        v0 = J_world_T[c, 0] + w1 * p2 - w2 * p1
        v1 = J_world_T[c, 1] + w2 * p0 - w0 * p2
        v2 = J_world_T[c, 2] + w0 * p1 - w1 * p0
        for r in range(3):
            J[r, c] = pose[0, r] * v0 + pose[1, r] * v1 + pose[2, r] * v2
            J[3 + r, c] = pose[0, r] * w0 + pose[1, r] * w1 + pose[2, r] * w2


def _point_jacobian_numpy(robot, J_world_T, support, k, p, out):
    """The reference of :func:`_point_jacobian` (``robot``: the :class:`RobotModel`): from Pinocchio's WORLD
    joint Jacobian, the twist at the world origin (columns outside the joint's support are 0), so
    ṗ = v_0 + ω × p = (J_v − [p]x J_ω) q̇."""
    J = pin.getJointJacobian(robot.model, robot.data, robot._capsule_joint[k], pin.WORLD)
    np.subtract(J[:3], skew(p) @ J[3:], out=out)


@jit.kernel("void(float64[:, ::1], boolean[:, ::1], int64, float64[::1], float64[:, ::1])",
            reference=_point_jacobian_numpy, context=True)
def _point_jacobian(J_world_T, support, k, p, out):
    """:meth:`RobotModel.point_jacobian` in loops (tests/test_robot_model.py checks it equal): column c is
    v_0 + ω × p of the WORLD joint Jacobian's column on capsule ``k``'s support, 0 elsewhere."""
    p0, p1, p2 = p[0], p[1], p[2]
    for c in range(out.shape[1]):
        if support[k, c]:
            w0, w1, w2 = J_world_T[c, 3], J_world_T[c, 4], J_world_T[c, 5]
            out[0, c] = J_world_T[c, 0] + w1 * p2 - w2 * p1
            out[1, c] = J_world_T[c, 1] + w2 * p0 - w0 * p2
            out[2, c] = J_world_T[c, 2] + w0 * p1 - w1 * p0
        else:
            out[0, c], out[1, c], out[2, c] = 0.0, 0.0, 0.0


class RobotModel:
    """Pinocchio kinematics of the arm + the capsule geometry of its MuJoCo twin.

    Capsule ``k`` belongs to ``capsule_link[k]`` (1..nq = arm links, nq + 1 = camera body); its two end
    points are ordered along the chain (end 1 is nearer the flange), so :meth:`link_direction` points
    towards the tip.

    Per step, :meth:`update` runs Pinocchio's joint Jacobians (forward kinematics included) and reads its
    results through persistent numpy views of ``data.oMi`` and ``data.J`` (no Python access per joint, no
    allocation); the camera pose, its Jacobian and the capsule ends follow in one kernel. ``data.oMf`` is
    not updated (``pin.updateFramePlacements`` for who wants it).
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
        self._camera_pose = np.eye(4)
        # the results of the last update: the robot's own buffers, or the caller's (see update)
        self._own_J, self._own_ends = np.zeros((6, model.nv)), np.zeros((len(self.capsule_names), 2, 3))
        self._J, self._ends = self._own_J, self._own_ends
        self._bind_views()
        self._kinematics = jit.bind(_kinematics, self)  # its arguments: this model's buffers, J and ends checked
        self.update(np.zeros(self.nq))
        self.capsule_fixed_axis = self._fixed_axes()

    def _fixed_axes(self) -> tuple[int, ...]:
        """Per capsule, i when only the first joint moves it and that joint turns about the world axis e_i (the
        base joint of an upright arm: i = 2), else −1. Such a capsule's points move on circles about e_i, so
        row i of its J_P (eq. 22) is 0, and exactly so: a revolute joint about one of its own axes (RX, RY,
        RZ) keeps that axis's column of its rotation exactly, so ω = ±e_i at every q, and both v_0 = o × ω
        and ω × p have zero i-components (products with exact zeros)."""
        axes = []
        for k, jid in enumerate(self._capsule_joint):
            joint = self.model.joints[jid]
            axis = -1
            if (self.model.parents[jid] == 0 and np.count_nonzero(self._support[k]) == 1
                    and joint.shortname() in ("JointModelRX", "JointModelRY", "JointModelRZ")):
                w = self._J_world_T[joint.idx_v, 3:].tolist()  # its world axis (the same at every q)
                for i in range(3):
                    if abs(w[i]) == 1.0 and w[i - 1] == 0.0 and w[i - 2] == 0.0:
                        axis = i
            axes.append(axis)
        return tuple(axes)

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
        self._capsule_axis_column: list[int] = [self.model.joints[j].idx_v for j in self._capsule_joint]
        self._capsule_local = np.array(local)  # (K, 2, 3) in the body frame
        # The same end points in homogeneous coordinates of the parent JOINT frame (body frames are fixed
        # to their joint): per step, one batched product with the joint placements gives every end.
        in_joint = np.array([self.model.frames[f].placement.homogeneous for f in frames]).reshape(-1, 4, 4)
        ends_h = np.concatenate([self._capsule_local, np.ones((len(frames), 2, 1))], axis=2)
        self._capsule_local_joint_h = np.matmul(ends_h, in_joint.transpose(0, 2, 1))  # (K, 2, 4)
        self._capsule_local_joint = np.ascontiguousarray(self._capsule_local_joint_h[:, :, :3])
        cam = self.model.frames[self.camera_frame]
        self._camera_joint = int(cam.parentJoint)
        self._camera_in_joint = cam.placement.homogeneous.copy()
        # the capsules' joints, then the camera's (row K), as rows of the joint placements; and the columns
        # each one's motion depends on (its joint's support: the joints from the base to it)
        rows = [*self._capsule_joint, self._camera_joint]
        self._joint_rows = np.array(rows, dtype=np.int64)
        self._support = np.zeros((len(rows), self.model.nv), dtype=bool)
        for r, jid in enumerate(rows):
            for j in self.model.supports[jid]:
                if j > 0:
                    joint = self.model.joints[j]
                    self._support[r, joint.idx_v: joint.idx_v + joint.nv] = True

    def _bind_views(self) -> None:
        """Numpy views of Pinocchio's joint placements (njoints, 12) and WORLD joint Jacobian, transposed
        (nv, 6): valid as long as ``self.data`` lives, since Pinocchio never reallocates them.

        ``data.oMi`` is a std::vector of SE3 (a column-major 3×3 rotation, then the translation: 12
        contiguous doubles each); the layout is checked, not assumed.
        """
        oMi = self.data.oMi
        first = oMi[0].rotation
        base = first.__array_interface__["data"][0]
        stride = 12 * first.itemsize
        for j in range(self.model.njoints):
            at = base + j * stride
            if (oMi[j].rotation.__array_interface__["data"][0] != at or oMi[j].rotation.strides != (8, 24)
                    or oMi[j].translation.__array_interface__["data"][0] != at + 72):
                raise ModelError("Pinocchio's joint placements are not laid out as 12 contiguous doubles each")
        self._placements = np.lib.stride_tricks.as_strided(first, shape=(self.model.njoints, 12),
                                                           strides=(stride, first.itemsize))
        self._J_world_T = self.data.J.T
        if not (self._placements.flags.c_contiguous and self._J_world_T.flags.c_contiguous):
            raise ModelError("Pinocchio's placements or joint Jacobians are not contiguous")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_placements"], state["_J_world_T"]  # views into self.data: rebound on the copy's data
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)  # the copied data holds the placements and Jacobians of the last update
        self._bind_views()

    # ------------------------------------------------------------------ per-step kinematics
    def update(self, q: np.ndarray, J: np.ndarray | None = None, ends: np.ndarray | None = None) -> None:
        """Forward kinematics and joint Jacobians at ``q`` (once per control step), then the camera pose,
        its Jacobian and the capsule ends.

        ``J`` (6, nq) and ``ends`` (K, 2, 3), C-contiguous float64 buffers of the caller (the step state's),
        receive the camera Jacobian and the capsule ends directly, without a copy; the accessors read them
        there until the next update."""
        pin.computeJointJacobians(self.model, self.data, q)  # also runs forward kinematics
        J = self._own_J if J is None else J
        ends = self._own_ends if ends is None else ends
        if J is not self._J or ends is not self._ends:  # other buffers than last time: checked once
            self._J, self._ends = copy_target(J, self._own_J), copy_target(ends, self._own_ends)
        self._kinematics.call(self._placements, self._J_world_T, self._joint_rows, self._support,
                              self._capsule_local_joint, self._camera_in_joint, self._camera_pose, self._ends, self._J)

    def camera_pose(self, out: np.ndarray | None = None) -> np.ndarray:
        """(4, 4) world pose of the vision frame (x right, y down, z optical axis), into ``out`` if given."""
        return copy_into(self._camera_pose, out)

    def camera_jacobian(self, out: np.ndarray | None = None) -> np.ndarray:
        """(6, nq) J with v_c = J q̇, v_c = (v, ω) of the camera expressed in the camera frame (eq. 2):
        Pinocchio's LOCAL frame Jacobian."""
        return copy_into(self._J, out)

    def capsules(self, out: np.ndarray | None = None) -> np.ndarray:
        """(K, 2, 3) world end points of every collision capsule (camera body included)."""
        return copy_into(self._ends, out)

    def point_jacobian(self, capsule_index: int, p_world: np.ndarray,
                       out: np.ndarray | None = None) -> np.ndarray:
        """(3, nq) J_P of eq. (22): ṗ = J_P q̇ for the point ``p_world`` fixed to that capsule's body.

        From the body's joint Jacobian in the WORLD frame (the twist at the world origin).
        """
        if out is None:
            out = np.empty((3, self.nq))
        point_jacobian = _point_jacobian if out.shape == (3, self.nq) else _point_jacobian_numpy  # what it reads
        point_jacobian(self, self._J_world_T, self._support, capsule_index, p_world, out)
        return out

    def link_direction(self, capsule_index: int) -> np.ndarray:
        """(3,) unit vector along the capsule, towards the tip of the chain."""
        d = self._ends[capsule_index, 1] - self._ends[capsule_index, 0]
        return d / math.sqrt(d.dot(d))  # np.linalg.norm's value, without its dispatch

    def joint_axis(self, capsule_index: int) -> np.ndarray:
        """(3,) unit world axis of the joint that moves this capsule's body."""
        # data.J is in the WORLD frame: the angular part of a revolute column is its world axis.
        axis = self._J_world_T[self._capsule_axis_column[capsule_index], 3:]
        return axis / math.sqrt(axis.dot(axis))
