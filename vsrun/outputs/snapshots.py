"""The snapshot figure (the paper's Figs. 9 and 13): the arm, the obstacle and the target seen from a fixed
third-person camera at a few instants of a finished episode, side by side, with the time and the distance
under each frame.

It is drawn after the episode from the logged time series (``q``, the obstacle centres, ν2, the distance):
the scene is rebuilt from the episode's :class:`~vsrun.sim.scene.SceneSpec`, posed at each instant by
``mj_forward`` (no stepping, so nothing of the control loop is replayed) and rendered offscreen by MuJoCo
(set ``MUJOCO_GL=egl`` when headless).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from vsrun.episode.metrics import MetricSettings
from vsrun.episode.timeseries import Timeseries
from vsrun.errors import ConfigError
from vsrun.robot.camera_robot import q_to_pose
from vsrun.sim.obstacles import ARM_PARTS
from vsrun.sim.scene import SceneSpec, build_scene, place_capsule

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["SnapshotView", "SnapshotSettings", "Snapshot", "snapshot_instants", "render_snapshots",
           "snapshot_figure"]

_FLOOR_HALF_SIZE = 50.0  # m
_SEGMENT_RGBA = np.array([1.0, 0.9, 0.0, 1.0])  # the closest point's yellow, as in the Rerun recording
_POINT_RADIUS, _ROD_RADIUS = 0.012, 0.004  # m


@dataclass(frozen=True, slots=True)
class SnapshotView:
    """The fixed free camera (``mujoco.MjvCamera``): it looks at ``lookat`` (world, m) from ``distance`` (m),
    ``azimuth`` and ``elevation`` (deg, MuJoCo's convention); frames are ``width`` × ``height`` px.

    The default looks down from the front-left on the whole arm and the table with the target; in both
    case studies the obstacle is in view, clear of the links, from the interaction's start to its end.
    """

    lookat: tuple[float, float, float] = (0.33, 0.0, 0.46)
    distance: float = 1.5
    azimuth: float = 35.0
    elevation: float = -30.0
    width: int = 360  # 3 in at the figures' 120 dpi: drawn pixel for pixel
    height: int = 324

    def __post_init__(self) -> None:
        if len(self.lookat) != 3 or not np.all(np.isfinite(self.lookat)):
            raise ConfigError(f"record.snapshots.lookat: must be 3 finite numbers, got {list(self.lookat)!r}")
        if not self.distance > 0.0:
            raise ConfigError(f"record.snapshots.distance: must be positive, got {self.distance!r}")
        for name in ("width", "height"):
            if int(getattr(self, name)) <= 0:
                raise ConfigError(f"record.snapshots.{name}: must be positive, got {getattr(self, name)!r}")


@dataclass(frozen=True, slots=True)
class SnapshotSettings:
    """Which instants are drawn, and from where.

    ``times_s`` empty (default) picks them from the episode (:func:`snapshot_instants`): with an
    interaction its start, the closest approach, its end and the final instant; with obstacles that never
    relax the task the first instant, the closest approach and the final one; without obstacles ``count``
    instants spread evenly from the first to the last. Given ``times_s`` (s): the nearest logged steps.
    """

    times_s: tuple[float, ...] = ()
    count: int = 4
    view: SnapshotView = field(default_factory=SnapshotView, metadata={"config_prefix": ""})  # record.snapshots.*

    def __post_init__(self) -> None:
        if int(self.count) < 1:
            raise ConfigError(f"record.snapshots.count: must be >= 1, got {self.count!r}")
        if not np.all(np.isfinite(self.times_s)):
            raise ConfigError(f"record.snapshots.times_s: must be finite times (s), got {list(self.times_s)!r}")


@dataclass(frozen=True, slots=True)
class Snapshot:
    """One instant: the logged step ``index`` and what it is (``label``, may be empty)."""

    index: int
    label: str


def snapshot_instants(ts: Timeseries, relaxed_nu2: float = MetricSettings().relaxed_nu2,
                      settings: SnapshotSettings = SnapshotSettings()) -> list[Snapshot]:
    """The instants of :class:`SnapshotSettings` in time order, once each (a step that is two things, e.g.
    the closest approach at the interaction's end, keeps the first label). The interaction is where ν2
    exceeds ``relaxed_nu2``, the threshold of the metrics (``interaction_start_s``, ``interaction_end_s``)."""
    n = ts.n
    if n == 0:
        return []
    finite = np.flatnonzero(np.isfinite(ts.distance[:n]))
    if settings.times_s:
        picks = [(int(np.argmin(np.abs(ts.t[:n] - t))), "") for t in settings.times_s]
    elif finite.size:
        closest = (int(finite[np.argmin(ts.distance[finite])]), "closest approach")
        relaxed = np.flatnonzero(ts.nu2[:n] > relaxed_nu2)
        if relaxed.size:
            picks = [(int(relaxed[0]), "interaction start"), closest, (int(relaxed[-1]), "interaction end")]
        else:
            picks = [(0, "start"), closest]
        picks.append((n - 1, "final"))
    else:
        picks = [(int(k), "") for k in np.linspace(0, n - 1, int(settings.count)).round()]
    seen: dict[int, str] = {}
    for index, label in picks:
        seen.setdefault(index, label)
    return [Snapshot(index, seen[index]) for index in sorted(seen)]


def render_snapshots(ts: Timeseries, spec: SceneSpec, instants: list[Snapshot],
                     view: SnapshotView = SnapshotView()) -> np.ndarray:
    """(N, H, W, 3) uint8 frames of the scene of ``spec`` posed as logged at each instant."""
    model = build_scene(spec)
    model.vis.global_.offwidth = max(int(view.width), model.vis.global_.offwidth)
    model.vis.global_.offheight = max(int(view.height), model.vis.global_.offheight)
    # a floor to the horizon instead of the black void beyond its 3 m (only in this copy of the model)
    model.geom_size[model.geom("floor").id, :2] = _FLOOR_HALF_SIZE
    data = mujoco.MjData(model)
    obstacles = np.array([model.body_mocapid[model.body(f"obstacle{i}").id] for i in range(len(spec.obstacles))],
                         dtype=np.int64)
    radii = np.array([o.radius for o in spec.obstacles] + [r for a in spec.arms for r in a.radii])
    arms = [(arm, [model.body_mocapid[model.body(f"arm{i}_{part}").id] for part in ARM_PARTS])
            for i, arm in enumerate(spec.arms)]
    camera_mocap = model.body_mocapid[model.body("camera_free").id] if not spec.is_arm else -1
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat
    cam.distance, cam.azimuth, cam.elevation = view.distance, view.azimuth, view.elevation
    frames = np.empty((len(instants), int(view.height), int(view.width), 3), dtype=np.uint8)
    with mujoco.Renderer(model, height=int(view.height), width=int(view.width)) as renderer:
        for i, snap in enumerate(instants):
            q = ts.q[snap.index]
            if camera_mocap < 0:
                data.qpos[: len(q)] = q
            else:  # the free camera is a mocap body posed by q = (position, rotation vector)
                T = q_to_pose(q)
                data.mocap_pos[camera_mocap] = T[:3, 3]
                mujoco.mju_mat2Quat(data.mocap_quat[camera_mocap], T[:3, :3].ravel())
            data.mocap_pos[obstacles] = ts.obstacle_pos[snap.index, : len(obstacles)]
            for arm, ids in arms:  # posed by their own motion at that instant
                for (a, b), mocap in zip(arm.segments(float(ts.t[snap.index])), ids, strict=True):
                    place_capsule(data, mocap, a, b)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=cam)
            if np.isfinite(ts.distance[snap.index]):
                _add_closest_segment(renderer.scene, ts.control_point[snap.index], ts.obstacle_pos[snap.index],
                                     radii)
            renderer.render(out=frames[i])
    return frames


def _add_closest_segment(scene: mujoco.MjvScene, P: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> None:
    """The logged closest point P on the robot, joined to the nearest obstacle's surface (a yellow rod)."""
    to_centres = centres - P
    lengths = np.linalg.norm(to_centres, axis=1)
    m = int(np.argmin(lengths - radii))
    end = P + to_centres[m] * max(0.0, 1.0 - radii[m] / lengths[m])
    for kind, size in ((mujoco.mjtGeom.mjGEOM_SPHERE, _POINT_RADIUS), (mujoco.mjtGeom.mjGEOM_CAPSULE, _ROD_RADIUS)):
        if scene.ngeom == scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, kind, np.full(3, size), P, np.eye(3).ravel(), _SEGMENT_RGBA)
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            mujoco.mjv_connector(geom, kind, size, P, end)
        scene.ngeom += 1


def _caption(ts: Timeseries, snap: Snapshot) -> str:
    k = snap.index
    d = ts.distance[k]
    lines = [f"t = {ts.t[k]:.2f} s", f"d = {100.0 * d:.1f} cm, ν2 = {ts.nu2[k]:.2f}" if np.isfinite(d) else
             "no obstacle"]
    if snap.label:
        lines.append(f"({snap.label})")
    return "\n".join(lines)


def snapshot_figure(ts: Timeseries, instants: list[Snapshot], frames: np.ndarray) -> Figure:
    """The frames side by side, each captioned with its time, its distance robot–obstacle and ν2."""
    from matplotlib.figure import Figure  # here: the settings above are read by the config, at every start

    n = len(instants)
    h, w = frames.shape[1:3]
    # laid out in inches by hand: a layout engine would centre the aspect-locked frames in their cells
    frame_w, frame_h, gap, title, caption = 3.0, 3.0 * h / w, 0.08, 0.35, 0.65
    width, height = n * frame_w + (n + 1) * gap, frame_h + title + caption
    fig = Figure(figsize=(width, height))
    title = "Third-person view"
    if np.isfinite(ts.distance[: ts.n]).any():
        title += ": the obstacle (red) and its closest distance to the robot (yellow)"
    fig.suptitle(title, y=1.0 - 0.08 / height, va="top", fontsize="medium")
    for i, (snap, frame) in enumerate(zip(instants, frames, strict=True)):
        ax = fig.add_axes(((gap + i * (frame_w + gap)) / width, caption / height, frame_w / width,
                           frame_h / height))
        ax.imshow(frame)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(_caption(ts, snap), fontsize="small")
    return fig
