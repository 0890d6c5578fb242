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

from dataclasses import dataclass

import numpy as np

from vsrun.errors import FeatureError
from vsrun.vision.camera import PinholeCamera
from vsrun.vision.moments import Moments, image_moments

__all__ = ["REGION_CONTRAST", "MIN_REGION_PIXELS", "Region", "segment_region", "region_margin_px", "measure_region"]

REGION_CONTRAST = 60  # grey levels: target pixels read about 120-150 here, table and floor below 20
MIN_REGION_PIXELS = 30  # fewer: nothing to take moments of (out of view or covered)
_ORDER = 3  # the feature sets use moments of order <= 3 (their dense rows need order 4, computed inside)


@dataclass(frozen=True)
class Region:
    """One segmented frame: the moments (with rows when the plane was given), the pixel count, and the
    smallest distance (px) of a region pixel to the image border (0: the border cuts the region)."""

    moments: Moments
    pixels: int
    margin_px: float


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


def measure_region(mask: np.ndarray, camera: PinholeCamera, plane: np.ndarray | None) -> Region:
    """Moments (eq. 5, order ≤ 3) of the region ``mask`` seen by ``camera`` (the intrinsics the pipeline
    assumes), with their rows for the object plane 1/Z = A x + B y + C when ``plane`` is given.

    FeatureError when fewer than :data:`MIN_REGION_PIXELS` pixels are in the region."""
    pixels = int(np.count_nonzero(mask))
    if pixels < MIN_REGION_PIXELS:
        raise FeatureError(f"target region not visible ({pixels} pixels)")
    mom = image_moments(mask.astype(float), camera, plane, order=_ORDER)
    return Region(mom, pixels, region_margin_px(mask))
