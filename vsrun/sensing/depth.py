"""A depth camera fixed in the cell: its pixel rays, its image tiles, and its measurement model.

The camera frame is vsrun's (x right, y down, z along the optical axis), built from a position and a point
looked at with the world's z up. Pixel (i, j) of a ``width`` × ``height`` image with square pixels and the
vertical field of view ``fovy`` looks along x_n = (j + ½ − W/2) / f, y_n = (i + ½ − H/2) / f, f = (H/2) /
tan(fovy/2). A reading is the depth z (along the optical axis), as a Kinect gives it. Its noise is Gaussian
with σ(z) = c z² (the disparity error mapped to depth: Khoshelham and Elberink, Sensors 2012), and a pixel
returns nothing (NaN) outside the sensor's range, or at random.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vsrun import jit
from vsrun.sensing.params import SensingParams

__all__ = ["TILE_PX", "DepthGeometry", "depth_geometry", "depth_image_mm", "measure_depth"]

TILE_PX = 8  # the tiles of the region of interest: small enough to follow the robot, few enough to test cheaply


@dataclass(frozen=True, slots=True)
class DepthGeometry:
    """Where every pixel looks (world frame), and the tiles that group them.

    ``directions`` (N, 3) unit rays of the N = H W pixels in row-major order, ``axial`` (N,) their cosine to the
    optical axis (range = z / axial), ``pixel_angle`` the largest half-diagonal angle of a pixel (rad, at the
    image centre): a pixel's frustum lies within that angle of its ray. The tile t holds the pixels
    ``tile_pixels[tile_start[t]:tile_start[t + 1]]``; ``tile_directions`` (T, 3) are its unit mean rays and
    ``tile_angle`` (T,) the angle within which its pixels' frusta lie."""

    origin: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3) columns: the camera's x, y, z in the world
    width: int
    height: int
    focal_px: float
    directions: np.ndarray
    axial: np.ndarray
    pixel_angle: float
    tile_pixels: np.ndarray
    tile_start: np.ndarray
    tile_directions: np.ndarray
    tile_angle: np.ndarray

    @property
    def n_pixels(self) -> int:
        return self.width * self.height

    def points(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(n, 3) world points of ``pixels`` read at depths ``depth`` (n,)."""
        return self.origin + self.directions[pixels] * (depth / self.axial[pixels])[:, None]


def _look_at(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-9:  # looking straight up or down: x along the world's x
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def depth_geometry(params: SensingParams, tile_px: int = TILE_PX) -> DepthGeometry:
    """The rays and tiles of the depth camera of ``params``."""
    W, H = params.width, params.height
    origin = np.array(params.camera_position, dtype=float)
    R = _look_at(origin, np.array(params.camera_look_at, dtype=float))
    f = 0.5 * H / np.tan(np.radians(params.fovy_deg) / 2.0)
    cols, rows = np.meshgrid((np.arange(W) + 0.5 - W / 2.0) / f, (np.arange(H) + 0.5 - H / 2.0) / f)
    camera = np.stack([cols.ravel(), rows.ravel(), np.ones(W * H)], axis=1)
    norm = np.linalg.norm(camera, axis=1)
    directions = (camera / norm[:, None]) @ R.T
    tile_of = (np.arange(H)[:, None] // tile_px) * -(-W // tile_px) + (np.arange(W)[None, :] // tile_px)
    order = np.argsort(tile_of.ravel(), kind="stable")
    counts = np.bincount(tile_of.ravel())
    start = np.concatenate([[0], np.cumsum(counts)])
    mean = np.add.reduceat(directions[order], start[:-1], axis=0)
    mean /= np.linalg.norm(mean, axis=1, keepdims=True)
    pixel_angle = float(np.arctan(np.sqrt(0.5) / f))
    cos = np.clip(np.einsum("ij,ij->i", directions[order], np.repeat(mean, counts, axis=0)), -1.0, 1.0)
    tile_angle = np.maximum.reduceat(np.arccos(cos), start[:-1]) + pixel_angle
    return DepthGeometry(origin=origin, rotation=R, width=W, height=H, focal_px=float(f), directions=directions,
                         axial=1.0 / norm, pixel_angle=pixel_angle, tile_pixels=order.astype(np.int64),
                         tile_start=start.astype(np.int64), tile_directions=mean, tile_angle=tile_angle)


def measure_depth(depth: np.ndarray, params: SensingParams, rng: np.random.Generator) -> np.ndarray:
    """The readings of true depths ``depth`` (n,) (inf: no surface): Gaussian noise of σ = c z², NaN outside
    [``min_range_m``, ``max_range_m``] and for a share ``invalid_share`` of the pixels, at random."""
    noise = rng.standard_normal(depth.shape)
    lost = rng.random(depth.shape) if params.invalid_share > 0.0 else noise[:0]
    z = np.empty(depth.shape)
    _readings(depth, noise, lost, params.depth_noise_per_m, params.min_range_m, params.max_range_m,
              params.invalid_share, z)
    return z


def _readings_numpy(depth: np.ndarray, noise: np.ndarray, lost: np.ndarray, c: float, lo: float, hi: float,
                    share: float, out: np.ndarray) -> None:
    """:func:`_readings` in numpy (its reference)."""
    out[:] = depth + noise * (c * np.where(np.isfinite(depth), depth, 0.0) ** 2)
    invalid = ~((out >= lo) & (out <= hi))
    if share > 0.0:
        invalid |= lost < share
    out[invalid] = np.nan


@jit.kernel("void(float64[::1], float64[::1], float64[::1], float64, float64, float64, float64, float64[::1])",
            reference=_readings_numpy)
def _readings(depth, noise, lost, c, lo, hi, share, out):
    """``out`` = ``depth`` + ``noise`` c z² (z: the depth, 0 where infinite), NaN outside [``lo``, ``hi``] and where
    ``lost`` (uniform draws; empty when ``share`` is 0) is under ``share``."""
    for i in range(depth.shape[0]):
        d = depth[i]
        z = d if np.isfinite(d) else 0.0
        v = d + noise[i] * (c * (z * z))
        if not (v >= lo and v <= hi) or (share > 0.0 and lost[i] < share):
            v = np.nan
        out[i] = v


def depth_image_mm_numpy(pixels: np.ndarray, depth: np.ndarray, image: np.ndarray) -> None:
    """:func:`depth_image_mm` in numpy (its reference)."""
    image[pixels] = np.nan_to_num(np.round(depth * 1000.0), nan=0.0).clip(0, 65535).astype(np.uint16)


@jit.kernel("void(int64[::1], float64[::1], uint16[::1])", reference=depth_image_mm_numpy)
def depth_image_mm(pixels, depth, image):
    """The readings ``depth`` (m, NaN: none) of ``pixels`` into the row-major ``image`` in mm, as a Kinect gives
    them (uint16, rounded to the nearest, 0: no return)."""
    for i in range(pixels.shape[0]):
        v = depth[i] * 1000.0
        if np.isnan(v):
            image[pixels[i]] = 0
        else:
            image[pixels[i]] = np.uint16(min(max(np.round(v), 0.0), 65535.0))
