"""The eye-in-hand camera in the loop (``camera.source=image``): rendered frames at the camera's own rate,
measured features, and what the controller gets between frames and while the target is occluded.

A frame is rendered by MuJoCo (the obstacle included: it can pass between the camera and the target) only at
the steps :class:`vsrun.vision.camera_timing.FrameSchedule` names. Its measurement is either

- ``region``: the target face segmented by colour and its dense pixel moments (eq. 5,
  :mod:`vsrun.vision.region`), features and rows from those moments (the dense rows of eqs. 9–10 for the
  target plane); or
- ``markers``: the four corner discs (:mod:`vsrun.vision.detect`), features of the points (eqs. 7–8).

Pixels become normalised coordinates through the intrinsics the pipeline assumes, which may differ from the
rendering camera's (``camera.focal_scale``, ``camera.principal_offset_px``). The depths (markers) and the
target plane (region) that enter the interaction matrices come from the range sensor (the true geometry), the
desired depth, or the plane, as ``estimator.depth`` says.

Between frames, and during the latency, the features are the last accepted measurement's, held or predicted:
s ← s_k + L_k ξ, with ξ the camera's displacement since the frame's capture, known from the joint encoders
through the kinematics (first order of eq. 2; L_k the measurement's own rows).

Pixel noise (``camera.pixel_noise_std`` σ px): markers get it on their detected centres; a region on its edge,
moved by independent N(0, σ²) px at every pixel near it before the moments are taken
(:func:`vsrun.vision.region.jitter_boundary`). The convexity test of the occlusion rule reads the segmented
shape before that noise (a ragged edge is not an occluder's bite); the area test reads the noisy area.

Occlusion: a region measurement is rejected when it no longer has the target's shape (for a convex target: more
than a few pixels missing from its digital convex hull, :func:`vsrun.vision.region.convexity_defect`, which is 0
for a convex object seen whole), when its area m00 falls short of the area predicted from the last accepted one
(m00_k + L_m00 ξ) by more than ``camera.occlusion_area_tol``, or when the region or a marker is not found at
all (``camera.occlusion_check=false`` takes every frame in which the region is found). The features then go on
being predicted (or held) from the last accepted frame; occluded longer than ``camera.occlusion_max_s``, the
target counts as lost.
"""

from __future__ import annotations

import io
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from vsrun.episode.spec import CAMERA_FEATURES
from vsrun.errors import FeatureError
from vsrun.sim.world import World
from vsrun.vision.camera import PinholeCamera, point_interaction_matrix
from vsrun.vision.camera_timing import CameraTiming, FrameSchedule, camera_displacement, predict
from vsrun.vision.detect import detect_markers
from vsrun.vision.estimator import target_plane
from vsrun.vision.features import FeatureSet, FeatureValue
from vsrun.vision.moments import plane_depths
from vsrun.vision.region import jitter_boundary, measure_region, segment_region

__all__ = ["Measurement", "ImageSensor", "assumed_camera", "overlay_region", "is_convex", "encode_jpeg"]

_OVERLAY = np.array([255, 160, 0], dtype=np.uint8)  # the segmented region's tint in recorded frames
_DEFECT_PIXELS, _DEFECT_SHARE = 3, 0.002  # a convex target's region may miss this many hull pixels (ties, blur)


def is_convex(polygon: np.ndarray) -> bool:
    """Whether a simple polygon (N, 2), in order, is convex (every turn the same way)."""
    d = np.roll(polygon, -1, axis=0) - polygon
    turns = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    return bool(np.all(turns > 0.0) or np.all(turns < 0.0))


def assumed_camera(true: PinholeCamera, focal_scale: float, principal_offset_px: tuple[float, float]) -> PinholeCamera:
    """The intrinsics the pipeline believes: focal lengths × ``focal_scale``, principal point moved by
    ``principal_offset_px`` (u, v), same image size."""
    du, dv = principal_offset_px
    return PinholeCamera(fx=true.fx * focal_scale, fy=true.fy * focal_scale, cx=true.cx + du, cy=true.cy + dv,
                         width=true.width, height=true.height)


def overlay_region(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The frame with the segmented region tinted (what a recording shows of the segmentation)."""
    out = image.copy()
    out[mask] = (out[mask] // 2 + _OVERLAY // 2)
    return out


@dataclass(frozen=True, slots=True)
class Measurement:
    """One frame's features, measured at control step ``step`` from the camera pose ``T_wc``; ``xy`` the
    detected points (markers), ``area`` and ``area_row`` the region's m00 and its row (region)."""

    step: int
    T_wc: np.ndarray
    value: FeatureValue
    xy: np.ndarray | None
    Z: np.ndarray | None
    area: float = math.nan
    area_row: np.ndarray | None = None


class ImageSensor:
    """Renders, measures, and gives the controller its features at every control step."""

    def __init__(self, *, world: World, camera: PinholeCamera, assumed: PinholeCamera, feature_set: FeatureSet,
                 kind: str, timing: CameraTiming, depth: str, z_des: float, corners_world: np.ndarray, convex: bool,
                 control_dt: float, steps: int, pixel_noise_std: float, rng: np.random.Generator,
                 occlusion_check: bool, occlusion_area_tol: float, occlusion_max_s: float,
                 frame_stride: int) -> None:
        if kind not in CAMERA_FEATURES:
            raise FeatureError(f"camera.features: unknown {kind!r} (valid: {', '.join(CAMERA_FEATURES)})")
        self.world, self.camera, self.assumed = world, camera, assumed
        self.feature_set, self.kind, self.timing = feature_set, kind, timing
        self.depth, self.z_des, self.corners, self.convex = depth, z_des, corners_world, convex
        self.dt = control_dt
        self.schedule = FrameSchedule(timing, control_dt, steps)
        self.noise, self.rng = pixel_noise_std, rng
        self.check = occlusion_check
        self.area_tol, self.max_occluded_steps = occlusion_area_tol, occlusion_max_s / control_dt
        self.frame_stride = frame_stride
        n = corners_world.shape[0]
        self.out = feature_set.allocate(n)
        self._xi = np.zeros(6)
        self._plane = np.empty(3)
        self._exposure: np.ndarray | None = None
        self._queue: deque[tuple[int, Measurement | None, str]] = deque()
        self._good: Measurement | None = None
        self._last_s: np.ndarray | None = None
        self._last_recorded = -frame_stride
        self.frames = 0
        self.occluded_steps = 0
        self.occlusions = 0
        self.occluded = False
        self._occluded_for = 0  # steps of the current occlusion
        self._why = ""  # why the last rejected frame was rejected
        self.max_jump = 0.0

    # ------------------------------------------------------------------ one frame
    def _plane_of(self, T_wc: np.ndarray) -> np.ndarray:
        if self.depth == "desired":
            self._plane[:] = (0.0, 0.0, 1.0 / self.z_des)
            return self._plane.copy()
        return target_plane(T_wc, self.corners).copy()

    def measure(self, image: np.ndarray, step: int, T_wc: np.ndarray, Z_true: np.ndarray,
                noisy: bool = True) -> Measurement:
        """The features of one rendered frame (FeatureError when the target is not found in it); with the pixel
        noise unless ``noisy`` is false."""
        noise = self.noise if noisy else 0.0
        if self.kind == "region":
            mask = segment_region(image)
            edge = jitter_boundary(mask, noise, self.rng) if noise > 0.0 else mask
            region = measure_region(edge, self.assumed, self._plane_of(T_wc), shape=mask)
            if region.margin_px <= 0.0:
                raise FeatureError("the target region reaches the image border (its moments are truncated)")
            if self.check and self.convex and region.defect > _DEFECT_PIXELS + _DEFECT_SHARE * region.pixels:
                raise FeatureError(f"the target region is not convex ({region.defect} pixels missing: occluded)")
            value = self.feature_set.evaluate_moments(region.moments)
            return Measurement(step, T_wc.copy(), value, None, None, float(region.moments.m[0, 0]),
                               region.moments.L_m[0, 0].copy())
        uv = detect_markers(image, self.corners.shape[0])
        if noise > 0.0:
            uv = uv + self.rng.normal(scale=noise, size=uv.shape)
        xy = np.ascontiguousarray(self.assumed.to_normalized(uv))
        if self.depth == "desired":
            Z = np.full(xy.shape[0], self.z_des)
        elif self.depth == "plane":
            Z = plane_depths(xy, self._plane_of(T_wc))
        else:
            Z = Z_true.copy()
        return Measurement(step, T_wc.copy(), self.feature_set.evaluate(points=xy, depths=Z), xy, Z)

    def noisy_features(self, T_wc: np.ndarray) -> np.ndarray:
        """The region's features s in a frame rendered now, its edge under the noise (:func:`jitter_boundary`)."""
        mask = segment_region(self.world.render())
        region = measure_region(jitter_boundary(mask, self.noise, self.rng), self.assumed, self._plane_of(T_wc))
        return self.feature_set.evaluate_moments(region.moments).s

    def snapshot(self, T_wc: np.ndarray, Z_true: np.ndarray) -> FeatureValue:
        """The features of a frame rendered now (the desired view, taught by showing it), noise-free: a taught
        view is the mean of many frames, whose noise averages out."""
        return self.measure(self.world.render(), -1, T_wc, Z_true, noisy=False).value

    def _render(self, step: int) -> np.ndarray | None:
        """This step's render into the exposure; the exposed frame when this step captures one."""
        image = self.world.render()
        n = self.schedule.exposure_steps
        if n > 1:
            if self._exposure is None:
                self._exposure = np.zeros(image.shape)
            self._exposure += image
            if not self.schedule.captures[step]:
                return None
            image = np.rint(self._exposure / min(n, step + 1)).astype(np.uint8)  # the renders of the exposure
            self._exposure[...] = 0.0
        return image if self.schedule.captures[step] else None

    def _record(self, image: np.ndarray, step: int, frame_times: list[float], frames: list[bytes]) -> None:
        if self.frame_stride <= 0 or step - self._last_recorded < self.frame_stride:
            return
        shown = overlay_region(image, segment_region(image)) if self.kind == "region" else image
        frame_times.append(step * self.dt)
        frames.append(encode_jpeg(shown))
        self._last_recorded = step

    # ------------------------------------------------------------------ the control step
    def observe(self, step: int, T_wc: np.ndarray, xy: np.ndarray, Z: np.ndarray, frame_times: list[float],
                frames: list[bytes]) -> tuple[FeatureValue | None, str]:
        """The features for control step ``step`` (camera pose ``T_wc``; ``xy``, ``Z`` the corners' true view,
        overwritten with the measured or predicted points for markers), and why the target is lost ("" if not).
        """
        if self._good is None:  # before the first step the camera, at rest, has seen the start view
            self._good = self.measure(self.world.render(), step, T_wc, Z)
            self._last_s = self._good.value.s.copy()
        if self.schedule.renders[step]:
            image = self._render(step)
            if image is not None:
                self.frames += 1
                self._record(image, step, frame_times, frames)
                try:
                    m, why = self.measure(image, step, T_wc, Z), ""
                except FeatureError as e:
                    m, why = None, str(e)
                i = np.searchsorted(self.schedule.capture_steps, step)
                self._queue.append((int(self.schedule.ready_steps[i]), m, why))
        while self._queue and self._queue[0][0] <= step:
            _, m, why = self._queue.popleft()
            self._receive(m, why)
        if self.occluded:
            self.occluded_steps += 1
            if self._occluded_for > self.max_occluded_steps:
                return None, f"target occluded for {self._occluded_for * self.dt:.2f} s ({self._why})"
            self._occluded_for += 1
        value = self._output(T_wc, xy)
        jump = float(np.linalg.norm(value.s - self._last_s))
        self.max_jump = max(self.max_jump, jump)
        self._last_s[:] = value.s
        return value, ""

    def _receive(self, m: Measurement | None, why: str) -> None:
        """Accept a measurement, or reject it as occluded (not found, or an area short of the prediction)."""
        good = self._good
        if m is not None and self.kind == "region" and self.check:
            expected = good.area + float(good.area_row @ camera_displacement(good.T_wc, m.T_wc))
            if m.area < (1.0 - self.area_tol) * expected:
                m, why = None, f"visible area {m.area / expected:.0%} of the expected"
        if m is None:
            self._why = why
            if not self.occluded:
                self.occlusions += 1
                self._occluded_for = 0
            self.occluded = True
            return
        self.occluded = False
        self._good = m

    def _output(self, T_wc: np.ndarray, xy: np.ndarray) -> FeatureValue:
        """The last accepted measurement, held or predicted to the pose ``T_wc``, into the sensor's buffers."""
        good, out = self._good, self.out
        if self.timing.between_frames == "hold":
            self._xi[:] = 0.0
        else:
            self._xi[:] = camera_displacement(good.T_wc, T_wc)
        v = good.value
        predict(v.s, v.L, self._xi, out.s)
        out.L[...] = v.L
        if out.s1.base is not out.s:  # the points set: its kept task is not rows of s
            predict(v.s1, v.L1, self._xi, out.s1)
            out.L1[...] = v.L1
        if good.xy is not None:  # markers: the points themselves, predicted the same way (eq. 3)
            predict(good.xy.ravel(), point_interaction_matrix(good.xy, good.Z), self._xi, xy.reshape(-1))
        return out

    def metrics(self, converged: bool) -> dict[str, object]:
        """The camera's entries of metrics.json (:data:`vsrun.episode.metrics.CAMERA_METRIC_KEYS`)."""
        return {
            "camera_frames": self.frames,
            "occluded_s": self.occluded_steps * self.dt,
            "occlusions": self.occlusions,
            "max_feature_jump": self.max_jump,
            "occlusion_recovered": (not self.occluded and converged) if self.occlusions else None,
        }


def encode_jpeg(image: np.ndarray, quality: int = 85) -> bytes:
    """A rendered frame as JPEG bytes, for the recording."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()
