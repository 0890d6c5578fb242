"""An episode as a Rerun recording: the 3-D scene, the camera image plane, the paper's plots and the episode's facts.

Everything per step is sent column-wise (``send_columns``: one call per entity over all steps), which is what
makes a 15 000-step episode cheap to record; a per-step ``log`` loop would dominate the run time.
Scalars keep the full control rate. 3-D and image entities are decimated (``decimate``, default
:data:`DEFAULT_DECIMATE`: every 10th control step, 100 Hz at 1 kHz control, still above the viewer's
frame rate); the last step is always included, so the final configuration is shown exactly. The
decimation is about file size and viewer memory, not write time.

Entity tree (world frame z up, metres; timeline ``time`` in seconds):

- ``world/robot`` link capsules, ``world/obstacles`` the true obstacles (spheres, and the capsules of a
  human arm), ``world/sensed/obstacles`` and ``world/sensed/uncertainty`` what the controller saw of them
  (the estimate and its 3σ sphere, with a sensor only), ``world/control_point`` closest point P,
  ``world/environment`` the table (box), ``world/target`` target outline, ``world/camera_path`` the camera's
  path so far, ``world/desired_camera`` the desired camera pose;
- ``world/camera`` camera pose with ``world/camera/image`` pinhole (Rerun's default RDF convention: x right,
  y down, z forward, the same as vsrun's camera frame) holding, in pixels, the corner points, their
  image-plane trajectories so far, the desired points and outline, the image border and, with
  ``camera.source=image``, the rendered frame (``rgb``, the segmented region tinted);
- ``plots/*`` time series (``plots/qp``: active barrier rows, FOV slack and infeasible steps, only for a
  controller that solves a barrier QP);
- ``episode/summary`` the case, controller, feature set, sensing, camera and outcome as a text document, the
  same facts as the recording's properties (``episode``) and in its name;
- ``sensing/**``: what an obstacle sensor saw in its own frame (a depth image and its obstacle points),
  logged by the ``sensing`` callback of :func:`write_recording` and shown in the blueprint's Sensing view.

:func:`record_episode` is the one recording of an episode's result (a single run's, a campaign's worst pass):
its scene and plots, the camera's rendered frames and what its depth sensor read, decimated alike.

The trajectories grow with time: at time t a path holds the points up to t only.
"""

from __future__ import annotations

import functools
import math
import os
import socket
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal
from urllib.parse import urlsplit

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from vsrun.episode.depth import DepthRecording
from vsrun.episode.spec import EpisodeSpec
from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.io import atomic_path
from vsrun.outputs.settings import RecordSettings
from vsrun.outputs.tables import image_points_px, kept_features, rotation_to_quaternion_wxyz, step_rows

if TYPE_CHECKING:
    from vsrun.episode.loop import EpisodeResult

__all__ = ["CONNECT_TIMEOUT_S", "DEFAULT_DECIMATE", "DEFAULT_URL", "PATH_VERTICES", "RecordMode", "blueprint",
           "episode_properties", "record_episode", "send_depth", "write_recording"]

RecordMode = Literal["off", "save", "spawn", "connect"]
Frames = tuple[np.ndarray, list[bytes]]  # times (F,), JPEG-encoded rendered frames
Properties = Mapping[str, str | float | int | bool | None]
DEFAULT_DECIMATE = 10
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"  # Rerun's own default for connect_grpc(None)
CONNECT_TIMEOUT_S = 5.0  # to reach the viewer's port, then again to hand it the whole recording
# A growing path is re-sent whole at each logged step (a latest-at value, so scrubbing shows it up to the
# cursor): its vertices are thinned to at most this many, which bounds the data at O(steps × PATH_VERTICES).
PATH_VERTICES = 200
_TIMELINE = "time"
_ROBOT_COLOR = (255, 140, 0)
_OBSTACLE_COLOR = (220, 40, 40)
_SENSED_COLOR = (60, 120, 255)
_TARGET_COLOR = (40, 160, 40)
_DESIRED_COLOR = (0, 200, 80)
# A plot's legend (top right) is about this high: a pad and a row per series, in a plot this high (one grid
# cell of a 1000 px high window); each plot's y range leaves that share free above its data.
_LEGEND_PAD_PX, _LEGEND_ROW_PX, _PLOT_PX = 20.0, 20.0, 165.0
_NO_LEGEND = ("joint_speeds",)  # one line per joint: a legend would fill the plot; the names show on hover
# the metrics a recording's summary names, in this order (those the episode has)
_SUMMARY_METRICS = ("status", "reason", "converged", "pose_reached", "final_error", "convergence_time_s",
                    "min_distance_m", "min_distance_link", "safety_violated", "environment_contact",
                    "relaxed_time_s", "resume_time_s", "pose_error_m", "pose_error_deg", "qp_infeasible_steps",
                    "occluded_s", "duration_s")


@dataclass(slots=True)
class _Series:
    """One plot entity: ``len(names)`` series over ``t`` (values (T, len(names)))."""

    path: str
    t: np.ndarray
    values: np.ndarray
    names: list[str]
    colors: list[tuple[int, int, int]] | None = None


def episode_properties(spec: EpisodeSpec | None, metrics: Mapping[str, Any], **facts: Any) -> dict[str, Any]:
    """What a recording says of its episode: ``facts`` first (the case, a campaign's pass...), the outcome, the
    controller, feature set, robot, camera and sensing of ``spec``, then the key metrics."""
    props: dict[str, Any] = dict(facts)
    props.update({k: metrics[k] for k in _SUMMARY_METRICS[:2] if k in metrics})  # the outcome before the setting
    if spec is not None:
        camera = spec.sensor.source if spec.sensor.source != "image" else f"image ({spec.sensor.features})"
        props.update(controller=spec.controller.kind, features=spec.features, robot=spec.scene.robot,
                     camera=camera, sensing=spec.sensing.kind,
                     spheres=len(spec.scene.obstacles), human_arms=len(spec.scene.arms))
    props.update({k: metrics[k] for k in _SUMMARY_METRICS[2:] if k in metrics})
    return props


def _clean(value: Any) -> str | float | int | bool | None:
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return str(value)


def _summary_markdown(title: str, props: Properties) -> str:
    """The facts as a Markdown headline (``title``) over a table of all of them."""
    def cell(value: Any) -> str:
        if value is None:
            return "–"
        return f"{value:.4g}" if isinstance(value, float) else str(value).replace("||", "‖").replace("|", "\\|")

    rows = [f"| {key} | {cell(value)} |" for key, value in props.items()]
    return "\n".join([f"### {title}" if title else "", "", "| fact | value |", "|---|---|", *rows])


def _send_properties(rec: rr.RecordingStream, props: Properties) -> None:
    """The facts as the recording's properties, its name (case · controller · status) and the Episode text."""
    props = {k: _clean(v) for k, v in props.items()}
    title = " · ".join(str(props[k]) for k in ("case", "controller", "status") if props.get(k) is not None)
    if title:
        rec.send_recording_name(title)
    rec.send_property("episode", rr.AnyValues(**props))
    rec.log("episode/summary", rr.TextDocument(_summary_markdown(title, props), media_type=rr.MediaType.MARKDOWN),
            static=True)


def blueprint(scene: SceneInfo | None = None, ts: Timeseries | None = None, *, sensing_view: bool = False,
              series: Mapping[str, list[_Series]] | None = None) -> rrb.Blueprint:
    """Layout after section IV.B, readable at a glance: the 3-D scene (Figs. 12/16, framed once) over the image
    plane; beside them a grid of the plots of Figs. 10/14 (distance, ν) and 11/15 (centroid, variance), the
    feature error, the joint speeds, the barrier QP's rows for a controller that solves one
    (``scene.solves_qp``), and the episode's facts. ``sensing_view`` adds a 2-D view of ``/sensing`` (what a sensor saw,
    such as a depth image) beside the image plane.

    With the episode (``scene``, ``ts``) the 3-D eye is fixed on the workspace, and each plot's y range spans
    its data (``series``, from :func:`_plot_series`) with its top share free for the legend: no legend covers
    data; the joint speeds have none (one line per joint, named on hover)."""
    ranges = {entity: _range(items, legend=entity not in _NO_LEGEND) for entity, items in (series or {}).items()}
    kept = list(scene.kept_names) if scene is not None else []
    titles = (("distance", "Distance to obstacle [m]"), ("nu", "ν1, ν2 (eq. 20)"),
              ("centroid", f"Centroid ({', '.join(kept[:2])})" if kept else "Centroid"),
              ("variance", f"{'Area' if len(kept) == 3 else 'Variance'} ({', '.join(kept[2:])})" if kept
               else "Variance"),
              ("feature_error", "Feature error ‖s − s*‖"), ("joint_speeds", "Joint speeds [rad/s]"),
              ("qp", "Barrier QP"))
    plots: list[rrb.View] = [
        rrb.TimeSeriesView(name=title, origin=f"/plots/{entity}",
                           axis_y=rrb.ScalarAxis(range=ranges[entity]) if ranges.get(entity) else None,
                           plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=entity not in _NO_LEGEND))
        for entity, title in titles if entity != "qp" or scene is None or scene.solves_qp]
    plots.append(rrb.TextDocumentView(name="Episode", origin="/episode"))
    image = rrb.Spatial2DView(name="Image plane", origin="/world/camera/image")
    bottom = rrb.Horizontal(image, rrb.Spatial2DView(name="Sensing", origin="/sensing")) if sensing_view else image
    view3d = rrb.Spatial3DView(name="Scene", origin="/world", eye_controls=_eye(scene, ts))
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(view3d, bottom, row_shares=[3, 2]), rrb.Grid(*plots, grid_columns=2),
                       column_shares=[1, 1]),
        rrb.TimePanel(state="collapsed"),
        collapse_panels=True,
    )


def _range(items: list[_Series], legend: bool) -> tuple[float, float] | None:
    """The y range of a plot: its data's, with room on top for its ``legend`` (ν: at least [0, 1]).

    The legend is about :data:`_LEGEND_ROW_PX` high per entry in a plot of :data:`_PLOT_PX` (a grid cell of a
    1000 px high window): the range leaves that share free above the data."""
    values = np.concatenate([s.values.ravel() for s in items]) if items else np.zeros(0)
    values = values[np.isfinite(values)]
    if not values.size:
        return None
    lo, hi = float(values.min()), float(values.max())
    if items[0].path.startswith("plots/nu"):
        lo, hi = min(lo, 0.0), max(hi, 1.0)
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    lo -= 0.04 * span
    entries = sum(len(s.names) for s in items)
    free = min((_LEGEND_PAD_PX + _LEGEND_ROW_PX * entries) / _PLOT_PX, 0.6) if legend else 0.04
    return lo, lo + (hi - lo) / (1.0 - free)


def _eye(scene: SceneInfo | None, ts: Timeseries | None) -> rrb.EyeControls3D | None:
    """A fixed eye on the workspace (the robot's links over the episode, the target, the obstacles while they are
    within 2 ρ1), from the front right and above, far enough that all of it shows: the view does not re-frame
    as the obstacle moves."""
    if scene is None or ts is None or ts.n == 0:
        return None
    near = ts.distance[: ts.n] < 2.0 * scene.rho1  # the obstacles while they interact, not their whole approach
    pts = np.vstack([ts.capsules[: ts.n].reshape(-1, 3), np.asarray(scene.target_corners_world, dtype=float),
                     ts.obstacle_axes[: ts.n][near].reshape(-1, 3)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    target = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 0.3)
    direction = np.array([1.6, -1.0, 0.9])
    position = target + 2.2 * radius * direction / np.linalg.norm(direction)
    return rrb.EyeControls3D(position=position, look_target=target, eye_up=[0.0, 0.0, 1.0])


def _z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of the shortest rotations taking +z to unit ``direction`` (..., 3)."""
    q = np.concatenate([np.stack([-direction[..., 1], direction[..., 0], np.zeros(direction.shape[:-1])],
                                 -1), 1.0 + direction[..., 2:3]], -1)
    # Opposite to +z the shortest rotation is not unique: any half turn about a horizontal axis does.
    q[q[..., 3] < 1e-9] = (1.0, 0.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _send_capsules(rec: rr.RecordingStream, path: str, times: list[rr.TimeColumn], ends: np.ndarray) -> None:
    """Capsules over the logged rows: ``ends`` (R, K, 2, 3) their axes' end points (radii, colours: static)."""
    a, b = ends[:, :, 0], ends[:, :, 1]
    length = np.linalg.norm(b - a, axis=-1)
    # Zero-length capsules (spheres) have no direction; +z is as good as any.
    axis = np.where(length[..., None] > 0.0, (b - a) / np.maximum(length, 1e-12)[..., None], [0.0, 0.0, 1.0])
    rec.send_columns(path, times, rr.Capsules3D.columns(
        lengths=length.ravel(), translations=a.reshape(-1, 3), quaternions=_z_to(axis).reshape(-1, 4),
    ).partition(np.full(len(ends), ends.shape[1])))


def _path_so_far(points: np.ndarray, rows: np.ndarray) -> tuple[list[np.ndarray], np.ndarray]:
    """Growing paths: for each of ``rows``, every path of ``points`` (T, N, d) from the start to that row,
    thinned to at most :data:`PATH_VERTICES` vertices (the row itself always the last). Returns the strips, in
    row order (N per row), and the row lengths."""
    keep = step_rows(len(points), max(1, math.ceil(len(points) / PATH_VERTICES)))
    strips = []
    for r in rows:
        vertices = np.concatenate([keep[keep < r], [r]])
        path = points[vertices]  # (V, N, d)
        strips.extend(path[:, i] for i in range(points.shape[1]))
    return strips, np.full(len(rows), points.shape[1])


def _send_scene(rec: rr.RecordingStream, ts: Timeseries, scene: SceneInfo, rows: np.ndarray) -> None:
    times = [rr.TimeColumn(_TIMELINE, duration=ts.t[rows])]
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/robot", rr.Capsules3D.from_fields(radii=scene.capsule_radii, colors=_ROBOT_COLOR,
                                                     labels=scene.capsule_names, show_labels=False),
            static=True)
    _send_capsules(rec, "world/robot", times, ts.capsules[rows])

    m = ts.obstacle_axes.shape[1]
    if m:
        radii = np.asarray(scene.obstacle_radii, dtype=float)
        rec.log("world/obstacles", rr.Capsules3D.from_fields(radii=radii, colors=_OBSTACLE_COLOR), static=True)
        _send_capsules(rec, "world/obstacles", times, ts.obstacle_axes[rows])
        # A depth sensor's obstacles are not the true ones (one shadow capsule per robot capsule): its own
        # points show what it saw (send_depth).
        same_obstacles = ts.sensed_axes.shape[1] == m
        if same_obstacles and (np.any(ts.sensed_std[rows] > 0.0)
                               or not np.array_equal(ts.sensed_axes[rows], ts.obstacle_axes[rows])):
            # what the controller saw: the estimate as a wireframe, its 3σ sphere around each estimated point
            rec.log("world/sensed/obstacles", rr.Capsules3D.from_fields(
                radii=radii, colors=_SENSED_COLOR + (160,), fill_mode=rr.components.FillMode.MajorWireframe),
                static=True)
            _send_capsules(rec, "world/sensed/obstacles", times, ts.sensed_axes[rows])
            centres = ts.sensed_axes[rows].reshape(len(rows), -1, 3)
            rec.log("world/sensed/uncertainty", rr.Ellipsoids3D.from_fields(
                colors=_SENSED_COLOR + (40,), fill_mode=rr.components.FillMode.Solid), static=True)
            rec.send_columns("world/sensed/uncertainty", times, rr.Ellipsoids3D.columns(
                centers=centres.reshape(-1, 3),
                half_sizes=np.repeat(3.0 * ts.sensed_std[rows], 3 * centres.shape[1]).reshape(-1, 3),
            ).partition(np.full(len(rows), centres.shape[1])))

    # No control point when no obstacle is tracked: an empty batch clears the previous one.
    has_point = ts.control_link[rows] >= 0
    rec.send_columns("world/control_point", times, rr.Points3D.columns(
        positions=ts.control_point[rows][has_point]).partition(has_point.astype(int)))
    rec.log("world/control_point", rr.Points3D.from_fields(radii=0.015, colors=(255, 255, 0)), static=True)

    if scene.box_names:  # the environment the barriers keep the arm off (the table)
        rec.log("world/environment", rr.Boxes3D(
            centers=scene.box_centers, half_sizes=scene.box_half_sizes, quaternions=scene.box_quaternions,
            labels=scene.box_names, colors=(200, 200, 190)), static=True)

    corners = np.asarray(scene.target_corners_world, dtype=float)
    rec.log("world/target", rr.LineStrips3D([np.vstack([corners, corners[:1]])], colors=_TARGET_COLOR),
            static=True)
    strips, lengths = _path_so_far(ts.camera_pose[:, None, :3, 3], rows)
    rec.log("world/camera_path", rr.LineStrips3D.from_fields(colors=(80, 80, 255)), static=True)
    rec.send_columns("world/camera_path", times, rr.LineStrips3D.columns(strips=strips).partition(lengths))
    # Quaternions, not mat3x3: Rerun converts a batch of matrices one by one in Python.
    wxyz = rotation_to_quaternion_wxyz(ts.camera_pose[rows, :3, :3])
    rec.send_columns("world/camera", times, rr.Transform3D.columns(
        translation=ts.camera_pose[rows, :3, 3], quaternion=np.roll(wxyz, -1, axis=1)))
    goal = np.asarray(scene.desired_camera_pose, dtype=float)
    rec.log("world/desired_camera", rr.Transform3D(
        translation=goal[:3, 3], quaternion=np.roll(rotation_to_quaternion_wxyz(goal[:3, :3]), -1)),
        rr.TransformAxes3D(axis_length=0.05), static=True)
    rec.log("world/camera/image", rr.Pinhole(
        focal_length=[scene.fx, scene.fy], principal_point=[scene.cx, scene.cy],
        width=scene.image_width, height=scene.image_height, image_plane_distance=0.1), static=True)

    px = image_points_px(ts.image_points, scene)
    n = px.shape[1]
    labels = [str(i + 1) for i in range(n)]
    rec.send_columns("world/camera/image/corners", times, rr.Points2D.columns(
        positions=px[rows].reshape(-1, 2)).partition(np.full(len(rows), n)))
    rec.log("world/camera/image/corners", rr.Points2D.from_fields(radii=4.0, labels=labels), static=True)
    strips, lengths = _path_so_far(px, rows)
    rec.log("world/camera/image/trajectories", rr.LineStrips2D.from_fields(radii=1.0), static=True)
    rec.send_columns("world/camera/image/trajectories", times,
                     rr.LineStrips2D.columns(strips=strips).partition(lengths))
    desired = image_points_px(np.asarray(scene.desired_points, dtype=float), scene)
    if len(desired):
        rec.log("world/camera/image/desired", rr.Points2D(
            desired, radii=5.0, colors=_DESIRED_COLOR, labels=[f"{i}*" for i in labels], show_labels=False),
            rr.LineStrips2D([np.vstack([desired, desired[:1]])], colors=_DESIRED_COLOR, radii=0.75), static=True)
    w, h = scene.image_width, scene.image_height
    rec.log("world/camera/image/border", rr.LineStrips2D(
        [[[0, 0], [w, 0], [w, h], [0, h], [0, 0]]], colors=(128, 128, 128)), static=True)


def _plot_series(ts: Timeseries, scene: SceneInfo) -> dict[str, list[_Series]]:
    """The plots' series by plot (``plots/<plot>/...``), what :func:`_send_plots` sends and the blueprint's
    ranges are taken from."""
    finite = np.isfinite(ts.distance)  # inf means no obstacle: nothing to plot
    t = ts.t
    distance = [_Series("plots/distance/distance", t[finite], ts.distance[finite, None], ["‖D‖ min (true)"],
                        [_OBSTACLE_COLOR])]
    if not np.array_equal(ts.sensed_distance, ts.distance):  # what the controller saw, under a sensor
        sensed = finite & np.isfinite(ts.sensed_distance)  # inf: nothing sensed within reach
        distance.append(_Series("plots/distance/sensed", t[sensed], ts.sensed_distance[sensed, None],
                                ["‖D‖ sensed"], [_SENSED_COLOR]))
    # Constant thresholds need two points only.
    distance.append(_Series("plots/distance/rho", t[[0, -1]], np.tile([scene.rho1, scene.rho2], (2, 1)),
                            ["ρ1", "ρ2"], [(150, 150, 150), (255, 170, 0)]))
    names, s1, s1_des = kept_features(ts, scene)
    out = {"distance": distance,
           "nu": [_Series("plots/nu", t, np.stack([ts.nu1, ts.nu2], 1), ["ν1", "ν2"])]}
    pale = [(90, 140, 255), (255, 150, 60)], [(170, 200, 255), (255, 205, 160)]
    for group, cols in (("centroid", slice(0, 2)), ("variance", slice(2, None))):
        k = len(names[cols])
        out[group] = [_Series(f"plots/{group}", t, np.hstack([s1[:, cols], s1_des[:, cols]]),
                              names[cols] + [f"{name}*" for name in names[cols]],
                              (pale[0][:k] + pale[1][:k]) if k <= 2 else None)]
    out["feature_error"] = [_Series("plots/feature_error", t, ts.feature_error[:, None], ["‖s − s*‖"])]
    out["joint_speeds"] = [_Series("plots/joint_speeds", t, ts.qd, [f"q̇_{j + 1}" for j in range(ts.qd.shape[1])])]
    if scene.solves_qp:
        out["qp"] = [_Series("plots/qp", t, np.stack([ts.active_barriers, ts.max_slack, ts.qp_infeasible],
                                                     1).astype(float),
                             ["active barriers", "max FOV slack [px/s]", "infeasible"])]
    return out


def _send_plots(rec: rr.RecordingStream, series: Mapping[str, list[_Series]]) -> None:
    for items in series.values():
        for s in items:
            rec.log(s.path, rr.SeriesLines(names=s.names, colors=s.colors), static=True)
            rec.send_columns(s.path, [rr.TimeColumn(_TIMELINE, duration=s.t)],
                             rr.Scalars.columns(scalars=s.values.ravel()).partition(np.full(len(s.t), len(s.names))))


def _send_frames(rec: rr.RecordingStream, frames: Frames) -> None:
    """Rendered eye-in-hand frames (``camera.source=image``, JPEG; the segmented region tinted) behind the
    projected points.

    One log call per frame: frames are few (decimated) and each is one large blob, unlike the per-step
    scalars that go through ``send_columns``.
    """
    times, jpegs = frames
    for t, jpeg in zip(times, jpegs, strict=True):
        rec.set_time(_TIMELINE, duration=float(t))
        rec.log("world/camera/image/rgb", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))


def send_depth(rec: rr.RecordingStream, depth: DepthRecording, min_interval_s: float = 0.0) -> None:
    """What the depth sensor read (``sensing=depth``), for the ``sensing`` callback of :func:`write_recording`:
    ``sensing/depth`` each frame's depth image (mm; 0 where a pixel was not read or returned nothing), and in
    the 3-D scene ``world/sensed/depth_sensor`` its pose and frustum and ``world/sensed/depth_points`` the
    obstacle points left after self-filtering. Frames closer than ``min_interval_s`` to the last one sent are
    skipped (the recording's decimation)."""
    sensor = "world/sensed/depth_sensor"
    rec.log(sensor, rr.Transform3D(translation=depth.origin, mat3x3=depth.rotation), static=True)
    rec.log(sensor, rr.Pinhole(focal_length=depth.focal_px, width=depth.width, height=depth.height,
                               image_plane_distance=0.2), static=True)
    rec.log("world/sensed/depth_points", rr.Points3D.from_fields(radii=0.008, colors=(0, 200, 255)), static=True)
    last = -np.inf
    for frame in depth.frames:
        if frame.t - last < min_interval_s - 1e-9:
            continue
        last = frame.t
        rec.set_time(_TIMELINE, duration=float(frame.t))
        rec.log("sensing/depth", rr.DepthImage(frame.depth_mm, meter=1000.0))
        rec.log("world/sensed/depth_points", rr.Points3D(frame.points))


def _send_episode(rec: rr.RecordingStream, ts: Timeseries, scene: SceneInfo, decimate: int,
                  frames: Frames | None, series: Mapping[str, list[_Series]], properties: Properties | None) -> None:
    if properties:
        _send_properties(rec, properties)
    _send_scene(rec, ts, scene, step_rows(ts.n, decimate))
    _send_plots(rec, series)
    if frames is not None and len(frames[0]):
        _send_frames(rec, frames)


def write_recording(ts: Timeseries, scene: SceneInfo, path: str | os.PathLike[str] | None = None, *,
                    application_id: str = "vsrun", decimate: int = DEFAULT_DECIMATE,
                    mode: RecordMode = "save", url: str | None = None,
                    overwrite: bool = False, frames: Frames | None = None,
                    properties: Properties | None = None,
                    sensing: Callable[[rr.RecordingStream], None] | None = None) -> Path | None:
    """Record an episode with Rerun; returns the written .rrd path in ``save`` mode, else None.

    Modes: ``off`` does nothing; ``save`` writes ``path`` atomically (with the blueprint as default);
    ``spawn`` starts a Rerun viewer and streams to it; ``connect`` streams to a running viewer or server
    at ``url`` (``rerun+http://host:port/proxy``; None means Rerun's default local address).
    A dedicated RecordingStream is used, so recordings made in one process do not mix. ``frames``
    (times (F,), JPEG bytes of the rendered camera images at the pinhole's resolution) adds them.
    ``properties`` (:func:`episode_properties`: case, controller, outcome...) become the recording's
    properties, its name and the Episode text view. ``sensing`` logs, into the stream it is given, what an
    obstacle sensor saw: its images and points under ``sensing/**`` (shown in the blueprint's Sensing view,
    which it adds) and what it located in the scene under ``world/sensed/**``.

    Raises:
        ConfigError: unknown mode, ``decimate`` < 1, ``save`` without a path, an empty episode, or a
            ``connect`` url that is no ``host:port`` address.
        EpisodeError: ``path`` exists and ``overwrite`` is False; ``connect`` finds nothing listening at
            ``url`` or the viewer does not take the data within :data:`CONNECT_TIMEOUT_S`.
    """
    if mode not in ("off", "save", "spawn", "connect"):
        raise ConfigError(f"record mode must be off, save, spawn or connect, not {mode!r}")
    if decimate < 1:
        raise ConfigError(f"decimate must be a positive integer, not {decimate}")
    if mode == "off":
        return None
    ts = ts.trimmed()
    if ts.n == 0:
        raise ConfigError("cannot record an episode with no steps")
    series = _plot_series(ts, scene)
    layout = blueprint(scene, ts, series=series, sensing_view=sensing is not None)
    rec = rr.RecordingStream(application_id)

    def send() -> None:
        _send_episode(rec, ts, scene, decimate, frames, series, properties)
        if sensing is not None:
            sensing(rec)

    if mode == "save":
        if path is None:
            raise ConfigError("record=save needs a path for the .rrd file")
        with atomic_path(path, overwrite=overwrite) as tmp:
            rec.save(tmp, default_blueprint=layout)
            send()
            # disconnect() closes the file sink and writes the RRD footer; flush() alone does not.
            rec.disconnect()
        return Path(path)
    if mode == "spawn":
        rec.spawn(default_blueprint=layout)
        send()
        rec.flush()  # block until the viewer has the data; then release the connection
        rec.disconnect()
        return None
    url = url or DEFAULT_URL
    _check_listening(url)
    rec.connect_grpc(url, default_blueprint=layout)
    send()
    try:
        rec.flush(timeout_sec=CONNECT_TIMEOUT_S)  # until the viewer has the data; then release the connection
    except Exception as e:  # Rerun raises its own error type on timeout
        raise EpisodeError(f"record=connect: the viewer at {url} did not take the recording within "
                           f"{CONNECT_TIMEOUT_S:g} s ({' '.join(str(e).split())})") from None
    finally:
        rec.disconnect()
    return None


def record_episode(result: EpisodeResult, path: str | os.PathLike[str] | None,
                   settings: RecordSettings | None = None, *, overwrite: bool = False,
                   **facts: Any) -> Path | None:
    """The recording of an episode's ``result`` as ``settings`` ask (:func:`write_recording`'s modes, its
    decimation; the defaults without ``settings``): the time series and scene, the rendered camera frames
    (kept by the episode when its spec came from :func:`vsrun.outputs.settings.recorded_spec`) and, under
    ``sensing=depth``, what the depth sensor read, its frames thinned to the 3-D entities' interval.
    ``facts`` (the case, a campaign's pass...) lead the recording's properties (:func:`episode_properties`).
    A single run's recording and a campaign's worst passes are this one."""
    settings = settings or RecordSettings()
    ts, depth = result.timeseries, result.depth
    interval = settings.decimate * float(ts.t[1] - ts.t[0]) if ts.n > 1 else 0.0
    sensing = None if depth is None else functools.partial(send_depth, depth=depth, min_interval_s=interval)
    return write_recording(ts, result.scene, path, decimate=settings.decimate, mode=settings.mode,
                           url=settings.url, overwrite=overwrite, frames=result.frames,
                           properties=episode_properties(result.spec, result.metrics, **facts), sensing=sensing)


def _check_listening(url: str) -> None:
    """Refuse ``record=connect`` to an address where nothing listens, at once and in one line: Rerun itself
    would retry for seconds, logging each attempt, and then drop the recording without an error."""
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None:
        raise ConfigError(f"record.url: {url!r} is not a Rerun gRPC address (rerun+http://HOST:PORT/proxy)")
    try:
        with socket.create_connection((parts.hostname, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as e:
        raise EpisodeError(f"record=connect: nothing listens at {url} ({e.strerror or e}); start a viewer "
                           "(`rerun`) or a server (`rerun --serve-grpc`) there, or record to a file "
                           "(record=save)") from None
