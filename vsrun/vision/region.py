"""A planar target seen as a dense region in a rendered frame: colour segmentation and pixel moments (eq. 5).

The target face is one uniform colour (blue, ``TARGET_RGBA`` of the scene) on a table and floor that are not;
a pixel belongs to the region when its blue channel beats the larger of red and green by ``contrast`` grey
levels. The moments are then sums over the region's pixels at their centres, m_ij = Σ x^i y^j dA with
dA = 1/(fx fy) in normalised coordinates (eq. 5 by the midpoint rule, as ViSP's ``vpMomentObject::fromImage``
sums over the pixels of a binary image), and the rows of their interaction matrix are the dense closed form
of :func:`vsrun.vision.moments.dense_interaction` for the object plane (eqs. 9–10, Chaumette 2004).

Only the colour image is read, never MuJoCo's segmentation buffer (the tests use that as ground truth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from vsrun.errors import FeatureError
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.moments import Moments, image_moments

__all__ = ["REGION_CONTRAST", "MIN_REGION_PIXELS", "Region", "segment_region", "region_margin_px", "convexity_defect",
           "jitter_boundary", "measure_region"]

REGION_CONTRAST = 60  # grey levels: target pixels read about 120-150 here, table and floor below 20
MIN_REGION_PIXELS = 30  # fewer: nothing to take moments of (out of view or covered)
_ORDER = 3  # the feature sets use moments of order <= 3 (their dense rows need order 4, computed inside)


@dataclass(frozen=True)
class Region:
    """One segmented frame: the moments (with rows when the plane was given), the pixel count, the
    smallest distance (px) of a region pixel to the image border (0: the border cuts the region), and the
    pixels missing from its convex hull (:func:`convexity_defect`)."""

    moments: Moments
    pixels: int
    margin_px: float
    defect: int


def segment_region(image: np.ndarray, contrast: int = REGION_CONTRAST) -> np.ndarray:
    """(H, W) boolean mask of the target's pixels in an RGB uint8 (or float, same scale) image."""
    if image.ndim != 3 or image.shape[2] < 3:
        raise FeatureError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
    r, g, b = (image[..., i].astype(np.int16) for i in range(3))
    return b - np.maximum(r, g) > contrast


def region_margin_px(mask: np.ndarray) -> float:
    """Smallest distance in pixels from a region pixel's outer edge to the image border (0 when the region
    touches the border, i.e. the frame cuts it and its moments are truncated); −1 for an empty mask."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    if not rows.size:
        return -1.0
    h, w = mask.shape
    return float(min(rows[0], cols[0], h - 1 - rows[-1], w - 1 - cols[-1]))


def _cross(o: tuple[int, int], a: tuple[int, int], b: tuple[int, int]) -> int:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convexity_defect(mask: np.ndarray) -> int:
    """Pixels missing from the region's digital convex hull: 0 for the point-sampled image of a convex object.

    The pixels whose centres fall inside a convex object K are exactly the lattice points of the convex hull
    H of those centres (H ⊂ K since K is convex), and Pick's theorem counts those: A(H) + B/2 + 1, B the lattice
    points on H's boundary. A bite or a hole in the region (an occluder in front of a convex target) leaves
    lattice points of H uncounted; the defect is their number. H is the hull of the rows' extreme pixels
    (Andrew's monotone chain)."""
    rows = np.flatnonzero(mask.any(axis=1))
    if not rows.size:
        return 0
    sub = mask[rows]
    left = sub.argmax(axis=1)
    right = sub.shape[1] - 1 - sub[:, ::-1].argmax(axis=1)
    points = sorted(set(zip(left.tolist(), rows.tolist(), strict=True))
                    | set(zip(right.tolist(), rows.tolist(), strict=True)))
    if len(points) < 3:
        return int(max(0, len(points) and (max(right) - min(left) + 1) * rows.size - np.count_nonzero(mask)))
    hull: list[tuple[int, int]] = []
    for sweep in (points, points[::-1]):  # lower then upper chain
        start = len(hull)
        for p in sweep:
            while len(hull) >= start + 2 and _cross(hull[-2], hull[-1], p) <= 0:
                hull.pop()
            hull.append(p)
        hull.pop()  # each chain's last point starts the other
    area2, boundary = 0, 0
    for (x0, y0), (x1, y1) in zip(hull, hull[1:] + hull[:1], strict=True):
        area2 += x0 * y1 - x1 * y0
        boundary += math.gcd(abs(x1 - x0), abs(y1 - y0))
    lattice = (abs(area2) + boundary) // 2 + 1  # Pick: A + B/2 + 1 (2A and B have the same parity)
    return int(lattice - np.count_nonzero(mask))


def _shrink(mask: np.ndarray) -> np.ndarray:
    """The pixels of ``mask`` whose four neighbours are all in it (outside the image counts as outside)."""
    out = mask.copy()
    out[1:] &= mask[:-1]
    out[:-1] &= mask[1:]
    out[:, 1:] &= mask[:, :-1]
    out[:, :-1] &= mask[:, 1:]
    out[0], out[-1], out[:, 0], out[:, -1] = False, False, False, False
    return out


def _grow(mask: np.ndarray) -> np.ndarray:
    """``mask`` with every four-neighbour of its pixels."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def jitter_boundary(mask: np.ndarray, sigma_px: float, rng: np.random.Generator) -> np.ndarray:
    """The region with its edge moved by independent Gaussian noise of ``sigma_px`` pixels at every pixel near
    it (the edge-localisation noise of a camera, the region's reading of ``camera.pixel_noise_std``).

    A pixel in the k-th ring inside the edge (k steps of four-neighbours from the outside; its centre about
    k − ½ px from the edge) leaves the region where its displacement e ~ N(0, σ²) is below −(k − ½); a pixel
    of the k-th ring outside joins where e > k − ½; rings to k = ⌈3σ + ½⌉. A new mask; ``mask`` for σ = 0."""
    if not sigma_px > 0.0:
        return mask
    out = mask.copy()
    inner, outer = mask, mask
    for k in range(1, math.ceil(3.0 * sigma_px + 0.5) + 1):
        shrunk, grown = _shrink(inner), _grow(outer)
        threshold = (k - 0.5) / sigma_px  # in standard deviations
        for ring, value, sign in ((inner & ~shrunk, False, -1.0), (grown & ~outer, True, 1.0)):
            rows, cols = np.nonzero(ring)
            flip = sign * rng.standard_normal(rows.size) > threshold
            out[rows[flip], cols[flip]] = value
        inner, outer = shrunk, grown
    return out


def measure_region(mask: np.ndarray, camera: PinholeCamera, plane: np.ndarray | None,
                   shape: np.ndarray | None = None) -> Region:
    """Moments (eq. 5, order ≤ 3) of the region ``mask`` seen by ``camera`` (the intrinsics the pipeline
    assumes), with their rows for the object plane 1/Z = A x + B y + C when ``plane`` is given; the
    convexity defect of ``shape`` (default ``mask``: the segmentation's shape, when the moments are taken
    of a noisy edge).

    FeatureError when fewer than :data:`MIN_REGION_PIXELS` pixels are in the region."""
    pixels = int(np.count_nonzero(mask))
    if pixels < MIN_REGION_PIXELS:
        raise FeatureError(f"target region not visible ({pixels} pixels)")
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    window = mask[rows[0]: rows[-1] + 1, cols[0]: cols[-1] + 1]  # the region's bounding box: the same sums
    mom = image_moments(window.astype(float), camera, plane, order=_ORDER, origin=(int(cols[0]), int(rows[0])))
    defect = convexity_defect(window) if shape is None else convexity_defect(shape)
    return Region(mom, pixels, region_margin_px(mask), defect)
