"""The depth camera in the loop of ``sensing=depth``: it reads the cell at its rate, removes what the known
scene explains, and gives the controller the occupied space as the capsules closest to the robot's.

A frame, at the first control step at or after each sample instant (``rate_hz``):

1. the tiles whose rays pass within ``roi_m`` of the robot are cast (:func:`vsrun.safety.depth_space.tiles_near`:
   the others cannot bring an obstacle nearer than that), and read with the sensor's noise and invalid pixels
   (:func:`vsrun.sensing.depth.measure_depth`);
2. self-filtering by the known geometry, no segmentation: a reading is the static scene's where it is no nearer
   than the static scene's depth at that pixel (cast once, from the static geoms alone) less k σ, and the robot's
   where it lies within k σ + its footprint of a robot capsule at the frame's joint configuration; a reading
   with fewer than :data:`MIN_NEIGHBOURS` such neighbours is taken for noise;
3. the rest are obstacle pixels; their shadows (reading − k σ to behind the robot, :func:`shadows`) give, per
   robot capsule, the closest one (:func:`closest_shadows`), each shadow in one slot (that of the first capsule
   it is closest to: a shadow closest to several capsules would repeat its pairs, the same barrier rows);
4. the centroid of the obstacle points is a measurement of a Kalman track (:class:`vsrun.sensing.kalman.KalmanTrack`),
   whose velocity is the obstacle's: the sensed data alone.

The frame arrives ``latency_s`` later. At every control step the controller sees the K slots of the newest
arrived frame, moved by the track's velocity over their age, with that velocity: ``n_obstacles`` = K for the
controller. A slot with no shadow is parked :data:`ABSENT_M` away.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from vsrun import jit
from vsrun.episode.metrics import DEPTH_METRIC_KEYS
from vsrun.safety.depth_space import closest_shadows, far_range, robot_pixels, shadows, tiles_near
from vsrun.sensing.depth import DepthGeometry, depth_geometry, depth_image_mm, measure_depth
from vsrun.sensing.kalman import KalmanTrack
from vsrun.sensing.params import SensingParams
from vsrun.sensing.sensor import ObstacleEstimate
from vsrun.sim.depth_camera import DepthCamera
from vsrun.sim.world import World

__all__ = ["ABSENT_M", "DepthFrame", "DepthRecording", "DepthSensor", "clustered", "depth_metrics"]

ABSENT_M = 1e3  # m: where a slot without an obstacle is parked (its distance is never within any reach)
STATIC_TOL_M = 0.005  # a reading nearer than the static depth by less than k σ + this is the static scene
FAR_SLACK_M = 0.1  # the shadows reach this far behind the robot of their frame (it moves until the next one)
MIN_NEIGHBOURS = 2  # of 8: a reading with fewer obstacle neighbours is taken for noise
LOST_FRAMES = 3  # frames without an obstacle point after which the track restarts at rest


@dataclass(slots=True)
class DepthFrame:
    """What one frame sensed, kept for the recording and the error metrics: its time, its depth image in mm (0:
    not read or no return), the obstacle points (n, 3) left after self-filtering, and per robot capsule the
    distance to the occupied space (inf: none within reach) beside the true one at the same instant (filled by
    the loop, which knows the truth)."""

    t: float
    depth_mm: np.ndarray
    points: np.ndarray
    sensed: np.ndarray
    true: np.ndarray


@dataclass(slots=True)
class DepthRecording:
    """The depth camera (its pose: ``origin``, ``rotation`` with columns x right, y down, z forward; its pinhole)
    and what it read, frame by frame: for the recording."""

    origin: np.ndarray
    rotation: np.ndarray
    focal_px: float
    width: int
    height: int
    frames: list[DepthFrame]


def depth_metrics(frames: list[DepthFrame], reach: float) -> dict[str, float | int | None]:
    """The depth pipeline's distance error at its frames, over every robot capsule whose true distance is under
    ``reach``: of sensed − true where something was sensed (negative: conservative) the median, 99th percentile
    and largest, in m; and the share of those capsules that sensed nothing at all (an obstacle that no pixel sees:
    hidden by the table or the robot, or outside the view)."""
    if not frames:
        return dict.fromkeys(DEPTH_METRIC_KEYS)
    sensed, true = np.array([f.sensed for f in frames]), np.array([f.true for f in frames])
    near = true < reach
    seen = near & np.isfinite(sensed)
    out = {**dict.fromkeys(DEPTH_METRIC_KEYS), "depth_frames": len(frames)}
    if near.any():
        out["depth_unseen_share"] = float(1.0 - seen.sum() / near.sum())
    if seen.any():
        error = sensed[seen] - true[seen]
        out.update(depth_error_median_m=float(np.median(error)), depth_error_p99_m=float(np.quantile(error, 0.99)),
                   depth_error_max_m=float(error.max()))
    return out


def clustered_numpy(pixels: np.ndarray, mask: np.ndarray, least: int, out: np.ndarray) -> None:
    """:func:`clustered` in numpy (its reference)."""
    mask[1:-1, 1:-1].flat[pixels] = True  # the interior is the (H, W) image, row-major like ``pixels``
    count = (mask[:-2, :-2].astype(np.int8) + mask[:-2, 1:-1] + mask[:-2, 2:] + mask[1:-1, :-2] + mask[1:-1, 2:]
             + mask[2:, :-2] + mask[2:, 1:-1] + mask[2:, 2:])
    mask[1:-1, 1:-1].flat[pixels] = False
    out[:] = count.ravel()[pixels] >= least


@jit.kernel("void(int64[::1], boolean[:, ::1], int64, boolean[::1])", reference=clustered_numpy, scratch=("mask",))
def clustered(pixels, mask, least, out):
    """``out``: which of ``pixels`` (row-major indices of an H × W image) have at least ``least`` of the others
    among their 8 neighbours; ``mask`` (H + 2, W + 2) all False is the work space, left all False."""
    W = mask.shape[1] - 2
    for i in range(pixels.shape[0]):
        mask[pixels[i] // W + 1, pixels[i] % W + 1] = True
    for i in range(pixels.shape[0]):
        r, c = pixels[i] // W + 1, pixels[i] % W + 1
        count = 0
        for dr in range(-1, 2):
            for dc in range(-1, 2):
                if (dr != 0 or dc != 0) and mask[r + dr, c + dc]:
                    count += 1
        out[i] = count >= least
    for i in range(pixels.shape[0]):
        mask[pixels[i] // W + 1, pixels[i] % W + 1] = False


class DepthSensor:
    """The ``sensing=depth`` sensor of an episode: ``due(t)``, ``measure(t, ends)``, ``estimate(t)`` like the
    sensors of :mod:`vsrun.sensing.sensor` (see the module docstring)."""

    def __init__(self, params: SensingParams, world: World, capsule_radii: np.ndarray,
                 rng: np.random.Generator) -> None:
        self.params, self.rng, self.radii = params, rng, np.asarray(capsule_radii, dtype=float)
        self.geometry: DepthGeometry = depth_geometry(params)
        cutoff = params.max_range_m / self.geometry.axial.min()  # the range of the farthest reading
        self.camera = DepthCamera(world.model, world.data, self.geometry, cutoff)
        self.static = self.camera.static_depth()
        k, c = params.noise_sigmas, params.depth_noise_per_m
        self.static_floor = self.static - (k * c * np.where(np.isfinite(self.static), self.static, 0.0) ** 2
                                           + STATIC_TOL_M)
        self.period = 1.0 / params.rate_hz
        self.kalman = KalmanTrack(1, params.model, params.process_noise, params.cluster_std_m**2,
                                  params.initial_speed_std_mps**2)
        K = self.radii.shape[0]
        self.pending: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray | None]] = deque()
        self.axes, self.axes_radii = np.zeros((K, 2, 3)), np.zeros(K)
        self.taken = 0.0
        self.estimate_ = ObstacleEstimate(points=np.zeros((2 * K, 3)), velocity=np.zeros((2 * K, 3)))
        self._mask = np.zeros((self.geometry.height + 2, self.geometry.width + 2), dtype=bool)
        self._tile_of = np.repeat(np.arange(self.geometry.tile_directions.shape[0]),
                                  np.diff(self.geometry.tile_start))  # the tile of each entry of tile_pixels
        self.frames: list[DepthFrame] = []
        self.reset()

    @property
    def n_obstacles(self) -> int:
        return self.radii.shape[0]

    def reset(self, truth: np.ndarray | None = None) -> None:
        self.pending.clear()
        self.frames.clear()
        self.axes[:] = ABSENT_M
        self.axes_radii[:] = 0.0
        self.tracking, self.unseen = False, 0
        self.next_sample, self.taken = 0.0, 0.0

    def recording(self) -> DepthRecording:
        g = self.geometry
        return DepthRecording(origin=g.origin, rotation=g.rotation, focal_px=g.focal_px, width=g.width, height=g.height,
                              frames=self.frames)

    def due(self, t: float) -> bool:
        return t >= self.next_sample - 1e-9

    def read(self, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's readings now (depth, NaN where invalid) at the pixels of the region of interest around the
        robot capsules ``ends`` (K, 2, 3); (pixels, depth)."""
        g = self.geometry
        near = tiles_near(g.origin, g.tile_directions, g.tile_angle, ends, self.radii, self.params.roi_m)
        if not near.any():
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        pixels = g.tile_pixels[near[self._tile_of]]  # tile by tile, as the tiles are numbered
        return pixels, measure_depth(self.camera.depth(pixels), self.params, self.rng)

    def obstacle_points(self, pixels: np.ndarray, depth: np.ndarray, ends: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Self-filtering: the readings that neither the static scene nor the robot (``ends``) explain, as
        (pixels, ranges, range standard deviations)."""
        g, p = self.geometry, self.params
        keep = np.isfinite(depth) & (depth < self.static_floor[pixels])
        pixels, depth = pixels[keep], depth[keep]
        ranges = depth / g.axial[pixels]
        sigma = p.depth_noise_per_m * depth**2 / g.axial[pixels]
        points = g.origin + g.directions[pixels] * ranges[:, None]
        robot = robot_pixels(points, ends, self.radii, p.noise_sigmas * sigma + ranges * np.tan(g.pixel_angle)
                             + STATIC_TOL_M)
        pixels, ranges, sigma = pixels[~robot], ranges[~robot], sigma[~robot]
        clustered = self._clustered(pixels)
        return pixels[clustered], ranges[clustered], sigma[clustered]

    def _clustered(self, pixels: np.ndarray) -> np.ndarray:
        """(n,) bool: the obstacle ``pixels`` with at least :data:`MIN_NEIGHBOURS` obstacle pixels among their 8
        neighbours. Noise beyond k σ strikes single pixels independently; a body covers neighbouring ones."""
        out = np.empty(pixels.shape[0], dtype=bool)
        clustered(pixels, self._mask, MIN_NEIGHBOURS, out)
        return out

    def measure(self, t: float, ends: np.ndarray) -> None:
        """The frame of the sample instant just passed (at the control step ``t``, the robot's capsules ``ends``
        there), to arrive at ``t + latency_s``."""
        while self.next_sample <= t + 1e-9:
            self.next_sample += self.period
        g, k = self.geometry, self.params.noise_sigmas
        pixels, depth = self.read(ends)
        obstacle, ranges, sigma = self.obstacle_points(pixels, depth, ends)
        points = g.origin + g.directions[obstacle] * ranges[:, None]
        axes, radii = shadows(g.origin, g.directions[obstacle], np.maximum(ranges - k * sigma, 0.0),
                              far_range(g.origin, ends, self.radii, FAR_SLACK_M), g.pixel_angle)
        index, distance = closest_shadows(ends, self.radii, axes, radii)
        # each shadow once, in the slot of the first capsule it is closest to: in every other slot it would repeat
        # the same pairs with every robot capsule (the same distances, barrier rows, repulsion)
        seen = np.zeros(self.n_obstacles, dtype=bool)
        seen[np.unique(index, return_index=True)[1]] = True
        seen &= index >= 0
        slot_axes, slot_radii = np.full((self.n_obstacles, 2, 3), ABSENT_M), np.zeros(self.n_obstacles)
        slot_axes[seen], slot_radii[seen] = axes[index[seen]], radii[index[seen]]
        self.pending.append((t, slot_axes, slot_radii, points.mean(axis=0) if points.shape[0] else None))
        image = np.zeros(g.n_pixels, dtype=np.uint16)
        depth_image_mm(pixels, depth, image)
        self.frames.append(DepthFrame(t=t, depth_mm=image.reshape(g.height, g.width), points=points.astype(np.float32),
                                      sensed=distance, true=np.full(self.n_obstacles, np.inf)))

    def _arrive(self, taken: float, axes: np.ndarray, radii: np.ndarray, centroid: np.ndarray | None) -> None:
        self.axes[:], self.axes_radii[:], self.taken = axes, radii, taken
        if centroid is None:
            self.unseen += 1
            self.tracking = self.tracking and self.unseen < LOST_FRAMES
            return
        self.unseen = 0
        if self.tracking:
            self.kalman.update(taken, centroid[None])
        else:
            self.kalman.start(taken, centroid[None])
            self.tracking = True

    def estimate(self, t: float) -> ObstacleEstimate:
        """Fold in every frame arrived by ``t``; the slots' capsules moved by the track's velocity to ``t``."""
        latency = self.params.latency_s
        while self.pending and self.pending[0][0] + latency <= t + 1e-9:
            self._arrive(*self.pending.popleft())
        e, K = self.estimate_, self.n_obstacles
        points = e.points.reshape(K, 2, 3)
        points[:] = self.axes
        if self.tracking:
            _, velocity, P = self.kalman.predict(t)
            present = self.axes_radii > 0.0
            points[present] += velocity[0] * (t - self.taken)
            e.velocity[:] = velocity[0]
            e.position_std, e.speed_std = float(np.sqrt(P[0, 0])), float(np.sqrt(P[1, 1]))
        else:
            e.velocity[:] = 0.0
            e.position_std, e.speed_std = 0.0, 0.0
        e.age_s = t - self.taken
        return e
