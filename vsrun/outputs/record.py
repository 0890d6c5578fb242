"""An episode as a Rerun recording: the 3-D scene, the camera image plane and the paper's plots.

Everything is sent column-wise (``send_columns``: one call per entity over all steps), which is what
makes a 15 000-step episode cheap to record; a per-step ``log`` loop would dominate the run time.
Scalars keep the full control rate. 3-D and image entities are decimated (``decimate``, default
:data:`DEFAULT_DECIMATE`: every 10th control step, 100 Hz at 1 kHz control, still above the viewer's
frame rate); the last step is always included, so the final configuration is shown exactly. The
decimation is about file size and viewer memory, not write time.

Entity tree (world frame z up, metres; timeline ``time`` in seconds):
``world/robot`` link capsules, ``world/target`` target outline, ``world/obstacles`` spheres,
``world/control_point`` closest point P, ``world/environment`` the table (box), ``world/camera_path``
camera trajectory,
``world/camera`` camera pose with ``world/camera/image`` pinhole (Rerun's default RDF convention:
x right, y down, z forward, the same as vsrun's camera frame) holding the corner points, their
image-plane trajectories and the image border in pixels; ``plots/*`` time series (``plots/qp``: active
barrier rows, FOV slack and infeasible steps of a barrier QP).
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from vsrun.episode.depth import DepthRecording
from vsrun.episode.timeseries import SceneInfo, Timeseries
from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.io import atomic_path
from vsrun.outputs.tables import image_points_px, kept_features, rotation_to_quaternion_wxyz, step_rows

__all__ = ["CONNECT_TIMEOUT_S", "DEFAULT_DECIMATE", "DEFAULT_URL", "RecordMode", "blueprint", "send_depth",
           "write_recording"]

RecordMode = Literal["off", "save", "spawn", "connect"]
Frames = tuple[np.ndarray, list[bytes]]  # times (F,), JPEG-encoded rendered frames
DEFAULT_DECIMATE = 10
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"  # Rerun's own default for connect_grpc(None)
CONNECT_TIMEOUT_S = 5.0  # to reach the viewer's port, then again to hand it the whole recording
_TIMELINE = "time"
_ROBOT_COLOR = (255, 140, 0)
_OBSTACLE_COLOR = (220, 40, 40)
_TARGET_COLOR = (40, 160, 40)


def blueprint() -> rrb.Blueprint:
    """Layout after section IV.B: 3-D scene and image plane (Figs. 12/16) beside the plots of
    Figs. 10/14 (distance, ν) and 11/15 (centroid, variance), then feature error and joint speeds."""
    plots = [
        rrb.TimeSeriesView(name="Distance to obstacle [m]", origin="/plots/distance"),
        rrb.TimeSeriesView(name="ν1, ν2", origin="/plots/nu"),
        rrb.TimeSeriesView(name="Centroid", origin="/plots/centroid"),
        rrb.TimeSeriesView(name="Variance", origin="/plots/variance"),
        rrb.TimeSeriesView(name="Feature error", origin="/plots/feature_error"),
        rrb.TimeSeriesView(name="Joint speeds [rad/s]", origin="/plots/joint_speeds"),
        rrb.TimeSeriesView(name="Barrier QP", origin="/plots/qp"),
    ]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="Scene", origin="/world"),
                rrb.Spatial2DView(name="Image plane", origin="/world/camera/image"),
            ),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(state="expanded"),
        collapse_panels=False,
    )


def _z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of the shortest rotations taking +z to unit ``direction`` (..., 3)."""
    q = np.concatenate([np.stack([-direction[..., 1], direction[..., 0], np.zeros(direction.shape[:-1])],
                                 -1), 1.0 + direction[..., 2:3]], -1)
    # Opposite to +z the shortest rotation is not unique: any half turn about a horizontal axis does.
    q[q[..., 3] < 1e-9] = (1.0, 0.0, 0.0, 0.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _send_scene(rec: rr.RecordingStream, ts: Timeseries, scene: SceneInfo, rows: np.ndarray) -> None:
    times = [rr.TimeColumn(_TIMELINE, duration=ts.t[rows])]
    k = ts.capsules.shape[1]
    a, b = ts.capsules[rows, :, 0], ts.capsules[rows, :, 1]
    length = np.linalg.norm(b - a, axis=-1)
    # Zero-length capsules (spheres) have no direction; +z is as good as any.
    axis = np.where(length[..., None] > 0.0, (b - a) / np.maximum(length, 1e-12)[..., None], [0.0, 0.0, 1.0])
    rec.log("world/robot", rr.Capsules3D.from_fields(radii=scene.capsule_radii, colors=_ROBOT_COLOR,
                                                     labels=scene.capsule_names, show_labels=False),
            static=True)
    rec.send_columns("world/robot", times, rr.Capsules3D.columns(
        lengths=length.ravel(), translations=a.reshape(-1, 3), quaternions=_z_to(axis).reshape(-1, 4),
    ).partition(np.full(len(rows), k)))

    m = ts.obstacle_pos.shape[1]
    if m:
        radii = np.asarray(scene.obstacle_radii, dtype=float)
        rec.log("world/obstacles", rr.Ellipsoids3D.from_fields(
            half_sizes=np.repeat(radii[:, None], 3, axis=1), colors=_OBSTACLE_COLOR), static=True)
        rec.send_columns("world/obstacles", times, rr.Ellipsoids3D.columns(
            centers=ts.obstacle_pos[rows].reshape(-1, 3)).partition(np.full(len(rows), m)))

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
    rec.log("world/camera_path", rr.LineStrips3D([ts.camera_pose[rows, :3, 3]], colors=(80, 80, 255)),
            static=True)
    # Quaternions, not mat3x3: Rerun converts a batch of matrices one by one in Python.
    wxyz = rotation_to_quaternion_wxyz(ts.camera_pose[rows, :3, :3])
    rec.send_columns("world/camera", times, rr.Transform3D.columns(
        translation=ts.camera_pose[rows, :3, 3], quaternion=np.roll(wxyz, -1, axis=1)))
    rec.log("world/camera/image", rr.Pinhole(
        focal_length=[scene.fx, scene.fy], principal_point=[scene.cx, scene.cy],
        width=scene.image_width, height=scene.image_height, image_plane_distance=0.1), static=True)

    px = image_points_px(ts.image_points[rows], scene)
    n = px.shape[1]
    rec.send_columns("world/camera/image/corners", times, rr.Points2D.columns(
        positions=px.reshape(-1, 2)).partition(np.full(len(rows), n)))
    rec.log("world/camera/image/corners", rr.Points2D.from_fields(
        radii=4.0, labels=[str(i + 1) for i in range(n)]), static=True)
    rec.log("world/camera/image/trajectories", rr.LineStrips2D(list(px.transpose(1, 0, 2)), radii=1.0),
            static=True)
    w, h = scene.image_width, scene.image_height
    rec.log("world/camera/image/border", rr.LineStrips2D(
        [[[0, 0], [w, 0], [w, h], [0, h], [0, 0]]], colors=(128, 128, 128)), static=True)


def _send_series(rec: rr.RecordingStream, path: str, t: np.ndarray, values: np.ndarray,
                 names: list[str]) -> None:
    """One plot entity holding ``len(names)`` series over ``t`` (values (T, len(names)))."""
    rec.log(path, rr.SeriesLines(names=names), static=True)
    rec.send_columns(path, [rr.TimeColumn(_TIMELINE, duration=t)],
                     rr.Scalars.columns(scalars=values.ravel()).partition(np.full(len(t), len(names))))


def _send_plots(rec: rr.RecordingStream, ts: Timeseries, scene: SceneInfo) -> None:
    finite = np.isfinite(ts.distance)  # inf means no obstacle: nothing to plot
    _send_series(rec, "plots/distance/distance", ts.t[finite], ts.distance[finite, None], ["‖D‖ min"])
    if not np.array_equal(ts.sensed_distance, ts.distance):  # what the controller saw, under a sensor
        sensed = finite & np.isfinite(ts.sensed_distance)  # inf: nothing sensed within reach
        _send_series(rec, "plots/distance/sensed", ts.t[sensed], ts.sensed_distance[sensed, None], ["‖D‖ sensed"])
    # Constant thresholds need two points only.
    ends = ts.t[[0, -1]]
    _send_series(rec, "plots/distance/rho", ends, np.tile([scene.rho1, scene.rho2], (2, 1)), ["ρ1", "ρ2"])
    _send_series(rec, "plots/nu", ts.t, np.stack([ts.nu1, ts.nu2], 1), ["ν1", "ν2"])
    names, s1, s1_des = kept_features(ts, scene)
    for group, cols in (("centroid", slice(0, 2)), ("variance", slice(2, None))):
        _send_series(rec, f"plots/{group}", ts.t, np.hstack([s1[:, cols], s1_des[:, cols]]),
                     names[cols] + [f"{name} desired" for name in names[cols]])
    _send_series(rec, "plots/feature_error", ts.t, ts.feature_error[:, None], ["‖s − s*‖"])
    _send_series(rec, "plots/joint_speeds", ts.t, ts.qd, [f"q̇_{j + 1}" for j in range(ts.qd.shape[1])])
    # what a barrier QP did (qp, extended, evade; zeros for the other controllers)
    _send_series(rec, "plots/qp", ts.t, np.stack([ts.active_barriers, ts.max_slack, ts.qp_infeasible], 1).astype(float),
                 ["active barriers", "max FOV slack [px/s]", "infeasible"])


def _send_frames(rec: rr.RecordingStream, frames: Frames) -> None:
    """Rendered eye-in-hand frames (``camera.source=image``, JPEG) behind the projected points.

    One log call per frame: frames are few (decimated) and each is one large blob, unlike the per-step
    scalars that go through ``send_columns``.
    """
    times, jpegs = frames
    for t, jpeg in zip(times, jpegs, strict=True):
        rec.set_time(_TIMELINE, duration=float(t))
        rec.log("world/camera/image/rgb", rr.EncodedImage(contents=jpeg, media_type="image/jpeg"))


def send_depth(rec: rr.RecordingStream, depth: DepthRecording, min_interval_s: float = 0.0) -> None:
    """What the depth sensor read (``sensing=depth``): under ``world/depth_sensor`` its pose and pinhole with
    each frame's depth image (mm; 0 where a pixel was not read or returned nothing), and ``world/depth_points``
    the obstacle points left after self-filtering, in the 3-D scene. Frames closer than ``min_interval_s`` to
    the last one sent are skipped (the recording's decimation)."""
    rec.log("world/depth_sensor", rr.Transform3D(translation=depth.origin, mat3x3=depth.rotation), static=True)
    rec.log("world/depth_sensor", rr.Pinhole(focal_length=depth.focal_px, width=depth.width, height=depth.height,
                                             image_plane_distance=0.2), static=True)
    rec.log("world/depth_points", rr.Points3D.from_fields(radii=0.008, colors=(0, 200, 255)), static=True)
    last = -np.inf
    for frame in depth.frames:
        if frame.t - last < min_interval_s - 1e-9:
            continue
        last = frame.t
        rec.set_time(_TIMELINE, duration=float(frame.t))
        rec.log("world/depth_sensor/depth", rr.DepthImage(frame.depth_mm, meter=1000.0))
        rec.log("world/depth_points", rr.Points3D(frame.points))


def _send_episode(rec: rr.RecordingStream, ts: Timeseries, scene: SceneInfo, decimate: int,
                  frames: Frames | None, depth: DepthRecording | None = None) -> None:
    _send_scene(rec, ts, scene, step_rows(ts.n, decimate))
    _send_plots(rec, ts, scene)
    if frames is not None and len(frames[0]):
        _send_frames(rec, frames)
    if depth is not None:
        send_depth(rec, depth, decimate * float(ts.t[1] - ts.t[0]) if ts.n > 1 else 0.0)


def write_recording(ts: Timeseries, scene: SceneInfo, path: str | os.PathLike[str] | None = None, *,
                    application_id: str = "vsrun", decimate: int = DEFAULT_DECIMATE,
                    mode: RecordMode = "save", url: str | None = None,
                    overwrite: bool = False, frames: Frames | None = None,
                    depth: DepthRecording | None = None) -> Path | None:
    """Record an episode with Rerun; returns the written .rrd path in ``save`` mode, else None.

    Modes: ``off`` does nothing; ``save`` writes ``path`` atomically (with the blueprint as default);
    ``spawn`` starts a Rerun viewer and streams to it; ``connect`` streams to a running viewer or server
    at ``url`` (``rerun+http://host:port/proxy``; None means Rerun's default local address).
    A dedicated RecordingStream is used, so recordings made in one process do not mix. ``frames``
    (times (F,), JPEG bytes of the rendered camera images at the pinhole's resolution) adds them, ``depth``
    the depth sensor's frames (:func:`send_depth`).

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
    rec = rr.RecordingStream(application_id)
    if mode == "save":
        if path is None:
            raise ConfigError("record=save needs a path for the .rrd file")
        with atomic_path(path, overwrite=overwrite) as tmp:
            rec.save(tmp, default_blueprint=blueprint())
            _send_episode(rec, ts, scene, decimate, frames, depth)
            # disconnect() closes the file sink and writes the RRD footer; flush() alone does not.
            rec.disconnect()
        return Path(path)
    if mode == "spawn":
        rec.spawn(default_blueprint=blueprint())
        _send_episode(rec, ts, scene, decimate, frames, depth)
        rec.flush()  # block until the viewer has the data; then release the connection
        rec.disconnect()
        return None
    url = url or DEFAULT_URL
    _check_listening(url)
    rec.connect_grpc(url, default_blueprint=blueprint())
    _send_episode(rec, ts, scene, decimate, frames, depth)
    try:
        rec.flush(timeout_sec=CONNECT_TIMEOUT_S)  # until the viewer has the data; then release the connection
    except Exception as e:  # Rerun raises its own error type on timeout
        raise EpisodeError(f"record=connect: the viewer at {url} did not take the recording within "
                           f"{CONNECT_TIMEOUT_S:g} s ({' '.join(str(e).split())})") from None
    finally:
        rec.disconnect()
    return None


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
