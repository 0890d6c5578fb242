"""The MuJoCo scene of an episode, built with MjSpec: robot (arm or free camera), floor, table, the planar
rectangle target, one kinematic (mocap) sphere per obstacle and one mocap capsule per part of each human arm.

Obstacle spheres and the target have contype = conaffinity = 0: they are seen, never felt, so an obstacle
can pass through the arm without pushing it (the proximity code measures the distance, eqs. 20–22).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from vsrun.errors import ConfigError
from vsrun.robot.model import CAMERA_MOUNT, DEFAULT_MJCF, robot_spec
from vsrun.sim.obstacles import ARM_PARTS, HumanArmSpec, ObstacleSpec

__all__ = [
    "FREE_CAMERA",
    "MOVING_GROUP",
    "TargetSpec",
    "CameraMount",
    "SceneSpec",
    "name_prefix",
    "build_scene",
    "target_corners",
    "target_pose",
    "place_capsule",
    "camera_pose_over_target",
    "CORNER_RGBA",
    "TARGET_RGBA",
    "OBSTACLE_RGBA",
    "ARM_RGBA",
]

FREE_CAMERA = "camera"  # robot name of the free-flying camera; any other name is an arm from its MJCF
# The free camera's body is attached from the arm's MJCF under this prefix (MjSpec attach needs one).
_FREE_CAMERA_PREFIX = "free_"
TARGET_RGBA = (0.1, 0.1, 0.6, 1.0)  # uniform face
OBSTACLE_RGBA = (0.9, 0.2, 0.2, 1.0)  # opaque: in the eye-in-hand view it hides what is behind it, as a hand does
ARM_RGBA = (0.9, 0.6, 0.4, 1.0)  # a human arm's parts, opaque for the same reason
MOVING_GROUP = 1  # the geom group of every geom that moves (robot links, obstacles); the static scene is group 0
CORNER_RGBA = ((1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0), (1.0, 1.0, 0.0, 1.0), (1.0, 0.0, 1.0, 1.0))
_CORNER_MARKER_RADIUS = 0.008  # m, discs centred on the corners, for rendered-image features
_TARGET_THICKNESS = 0.004  # m
_TABLE_HALF_SIZE = (0.2, 0.3)  # m, table top around the target
MAX_FOVY_DEG = 170.0
MAX_IMAGE_PX = 16384


def _vector3(value: Sequence[float], key: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{key}: must be 3 numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ConfigError(f"{key}: must be 3 finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class TargetSpec:
    """A planar target lying face-up (normal +z), yawed by ``yaw_deg``; ``center`` is the origin of its frame
    on the visible face in the world (m).

    By default a rectangle, long side ``width`` along its x axis. ``corners`` ((N, 2), target frame, in order
    around the boundary, N ≥ 3) makes it any simple polygon instead: the non-symmetric objects that the
    feature set ``s`` (p_x, p_y of eq. 19) is meant for. ``markers`` puts a coloured disc on every corner.
    """

    width: float = 0.16
    height: float = 0.10
    center: np.ndarray = field(default_factory=lambda: np.array([0.55, 0.0, 0.30]),
                               metadata={"config_type": list[float]})
    yaw_deg: float = 0.0
    # m, the desired camera-target distance along the optical axis (Z* of eq. 29, the case-study poses)
    depth_des: float = 0.2422
    corners: np.ndarray | None = field(default=(), metadata={"config_type": list[Any]})  # empty: the rectangle
    # the coloured corner discs (camera.features=markers); off for a bare region
    markers: bool = field(default=True, metadata={"config": False})

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector3(self.center, "target.center"))
        if not float(self.depth_des) > 0.0:
            raise ConfigError(f"target.depth_des: must be positive, got {self.depth_des!r}")
        for name in ("width", "height"):
            if not float(getattr(self, name)) > 0.0:
                raise ConfigError(f"target.{name}: must be positive, got {getattr(self, name)!r}")
        if self.corners is not None and len(self.corners) > 0:
            try:
                c = np.asarray(self.corners, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"target.corners: must be [[x, y], ...] numbers, got {self.corners!r}") from None
            if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 3 or not np.all(np.isfinite(c)):
                raise ConfigError(f"target.corners: need at least 3 rows [x, y] (m), got {self.corners!r}")
            object.__setattr__(self, "corners", c)
            return
        object.__setattr__(self, "corners", None)
        if float(self.width) == float(self.height):
            # s_x, s_y of eq. (30) are undefined for a square (I1 = 0, docs/derivations.md)
            raise ConfigError("target: width == height gives a square, whose features s_x, s_y are undefined")

    def local_corners(self) -> np.ndarray:
        """(N, 2) corners in the target frame: counter-clockwise from (−w/2, −h/2) for the rectangle."""
        if self.corners is not None:
            return self.corners
        w, h = self.width / 2.0, self.height / 2.0
        return np.array([[-w, -h], [w, -h], [w, h], [-w, h]])


@dataclass(frozen=True)
class CameraMount:
    """The eye-in-hand camera: ``offset`` = its position in the flange frame (m); pinhole intrinsics."""

    fovy_deg: float = 60.0
    width: int = 640
    height: int = 480
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3), metadata={"config_type": list[float]})

    def __post_init__(self) -> None:
        object.__setattr__(self, "offset", _vector3(self.offset, "camera.offset"))
        if not 0.0 < float(self.fovy_deg) < MAX_FOVY_DEG:
            raise ConfigError(f"camera.fovy_deg: must be in (0, {MAX_FOVY_DEG:g}), got {self.fovy_deg!r}")
        for name in ("width", "height"):
            if not 0 < int(getattr(self, name)) <= MAX_IMAGE_PX:
                raise ConfigError(f"camera.{name}: must be in 1..{MAX_IMAGE_PX} px, got {getattr(self, name)!r}")

    @property
    def focal_px(self) -> float:
        """f = (H/2) / tan(fovy/2): MuJoCo's fovy is vertical, pixels are square."""
        return 0.5 * self.height / np.tan(np.radians(self.fovy_deg) / 2.0)


@dataclass(frozen=True)
class SceneSpec:
    """``robot``: the arm's name (its model is the MJCF ``model``), or :data:`FREE_CAMERA`, the free camera
    (whose housing is the default model's camera body)."""

    target: TargetSpec = field(default_factory=TargetSpec)
    camera: CameraMount = field(default_factory=CameraMount)
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    arms: list[HumanArmSpec] = field(default_factory=list)  # after the spheres in the obstacle order
    physics_dt: float = 0.001
    robot: str = "lwr4"
    model: Path = DEFAULT_MJCF

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot:
            raise ConfigError(f"robot.name: must be a robot name, got {self.robot!r}")
        object.__setattr__(self, "model", Path(self.model))
        if self.is_arm and not self.model.is_file():
            raise ConfigError(f"robot.model: no such model file {str(self.model)!r}")
        if not float(self.physics_dt) > 0.0:
            raise ConfigError(f"scene.physics_dt: must be positive, got {self.physics_dt!r}")

    @property
    def is_arm(self) -> bool:
        return self.robot != FREE_CAMERA


def name_prefix(robot: str) -> str:
    """Prefix of the camera's site/camera/geom names in the compiled scene of ``robot``."""
    return _FREE_CAMERA_PREFIX if robot == FREE_CAMERA else ""


def target_pose(target: TargetSpec) -> np.ndarray:
    """(4, 4) world pose of the target frame (x along the long side, z the face normal, origin the centre)."""
    yaw = np.radians(target.yaw_deg)
    T = np.eye(4)
    T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
    T[:3, 3] = target.center
    return T


def target_corners(spec: SceneSpec | TargetSpec) -> np.ndarray:
    """(N, 3) world corners of the target face (:meth:`TargetSpec.local_corners`)."""
    target = spec.target if isinstance(spec, SceneSpec) else spec
    xy = target.local_corners()
    local = np.column_stack([xy, np.zeros(len(xy))])
    T = target_pose(target)
    return local @ T[:3, :3].T + T[:3, 3]


def camera_pose_over_target(target: TargetSpec, depth: float) -> np.ndarray:
    """(4, 4) vision-frame pose parallel to the target at ``depth``, optical axis through its centre, the
    long side along the camera x axis (the desired pose that reproduces eq. (30) at depth 0.2422 m)."""
    T_t = target_pose(target)
    x, z = T_t[:3, 0], -T_t[:3, 2]
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = x, np.cross(z, x), z
    T[:3, 3] = target.center - depth * z
    return T


def _add_target(s: mujoco.MjSpec, target: TargetSpec) -> None:
    world = s.worldbody
    T = target_pose(target)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, T[:3, :3].ravel())
    body = world.add_body(name="target", pos=target.center, quat=quat)
    if target.corners is None:
        body.add_geom(name="target_face", type=mujoco.mjtGeom.mjGEOM_BOX, contype=0, conaffinity=0,
                      size=[target.width / 2, target.height / 2, _TARGET_THICKNESS / 2],
                      pos=[0, 0, -_TARGET_THICKNESS / 2], rgba=TARGET_RGBA)
    else:
        _add_polygon_face(s, body, target.corners)
    for i, (cx, cy) in enumerate(target.local_corners() if target.markers else ()):
        # thin discs just above the face so they win the depth test
        body.add_geom(name=f"target_corner{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, contype=0, conaffinity=0,
                      size=[_CORNER_MARKER_RADIUS, 0.0002, 0], pos=[cx, cy, 0.0003],
                      rgba=CORNER_RGBA[i % len(CORNER_RGBA)])
    if target.center[2] > 0.0:
        hx, hy = _TABLE_HALF_SIZE
        hz = target.center[2] / 2.0
        world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, contype=0, conaffinity=1,
                       size=[hx, hy, hz], pos=[target.center[0], target.center[1], hz - _TARGET_THICKNESS],
                       rgba=[0.8, 0.8, 0.75, 1])


def _add_polygon_face(s: mujoco.MjSpec, body: mujoco.MjsBody, corners: np.ndarray) -> None:
    """A visual-only prism of the polygon (thickness ``_TARGET_THICKNESS`` below the face), fan-triangulated
    from the vertex mean: exact for convex and star-shaped polygons."""
    n = len(corners)
    centre = corners.mean(axis=0)
    ring = np.vstack([corners, centre[None]])
    top = np.column_stack([ring, np.zeros(n + 1)])
    vert = np.vstack([top, top - [0.0, 0.0, _TARGET_THICKNESS]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [[n, i, j], [2 * n + 1, n + 1 + j, n + 1 + i], [i, n + 1 + i, n + 1 + j], [i, n + 1 + j, j]]
    s.add_mesh(name="target_face", uservert=vert.ravel().tolist(), userface=np.ravel(faces).tolist())
    body.add_geom(name="target_face", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="target_face", contype=0,
                  conaffinity=0, rgba=TARGET_RGBA, group=0)


def place_capsule(data: mujoco.MjData, mocap: int, a: np.ndarray, b: np.ndarray) -> None:
    """Pose the mocap capsule ``mocap`` (its axis is the body's z) on the segment from ``a`` to ``b``."""
    data.mocap_pos[mocap] = 0.5 * (a + b)
    mujoco.mju_quatZ2Vec(data.mocap_quat[mocap], b - a)


def build_scene(spec: SceneSpec) -> mujoco.MjModel:
    """Compile the scene of ``spec`` (robot joints first, so qpos[:nq] is the robot's q)."""
    if spec.is_arm:
        s = robot_spec(spec.camera.offset, spec.model)
    else:
        s = mujoco.MjSpec()
        arm = robot_spec()
        s.option.timestep, s.option.integrator = arm.option.timestep, arm.option.integrator
        free = s.worldbody.add_body(name="camera_free", mocap=True)
        free.add_frame().attach_body(arm.body(CAMERA_MOUNT), _FREE_CAMERA_PREFIX, "")
    s.option.timestep = spec.physics_dt
    s.camera(name_prefix(spec.robot) + "eye").fovy = spec.camera.fovy_deg
    s.visual.global_.offwidth = max(int(spec.camera.width), s.visual.global_.offwidth)
    s.visual.global_.offheight = max(int(spec.camera.height), s.visual.global_.offheight)
    world = s.worldbody
    world.add_light(name="sun", pos=[0.5, 0.0, 2.5], dir=[0, 0, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1], contype=0, conaffinity=1,
                   rgba=[0.5, 0.55, 0.6, 1])
    _add_target(s, spec.target)
    for i, obstacle in enumerate(spec.obstacles):
        body = world.add_body(name=f"obstacle{i}", mocap=True, pos=obstacle.position(0.0))
        body.add_geom(name=f"obstacle{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[obstacle.radius, 0, 0],
                      contype=0, conaffinity=0, rgba=OBSTACLE_RGBA)
    for i, arm in enumerate(spec.arms):
        for part, radius, length in zip(ARM_PARTS, arm.radii, arm.lengths, strict=True):
            body = world.add_body(name=f"arm{i}_{part}", mocap=True)
            body.add_geom(name=f"arm{i}_{part}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, length / 2, 0],
                          contype=0, conaffinity=0, rgba=ARM_RGBA)
    model = s.compile()
    # what moves (the robot's links, the obstacles) in group 1, the static scene in group 0: a depth sensor
    # casts the static scene alone by its group (both groups are visible in every render)
    model.geom_group[model.body_weldid[model.geom_bodyid] != 0] = MOVING_GROUP
    return model
