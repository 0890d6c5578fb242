"""Corner markers in a rendered eye-in-hand image (``camera.source=image``).

The target carries one coloured disc per corner (red, green, yellow, magenta: ``CORNER_RGBA`` of the scene),
so each corner is found by its colour class and located at the centroid of its pixels — a sub-pixel
estimate of the projected disc centre. The marker index is the corner index, so no matching is needed.
"""

from __future__ import annotations

import numpy as np

from vsrun.errors import FeatureError

__all__ = ["MIN_MARKER_PIXELS", "marker_masks", "detect_markers"]

MIN_MARKER_PIXELS = 12  # fewer pixels: the marker is (nearly) out of view or occluded
_CONTRAST = 100  # grey levels by which a marker's defining channels beat the others


def marker_masks(image: np.ndarray) -> np.ndarray:
    """(4, H, W) boolean masks of the red, green, yellow and magenta marker pixels of an RGB uint8 image."""
    r, g, b = (image[..., i].astype(np.int16) for i in range(3))
    return np.stack([
        r - np.maximum(g, b) > _CONTRAST,
        g - np.maximum(r, b) > _CONTRAST,
        np.minimum(r, g) - b > _CONTRAST,
        np.minimum(r, b) - g > _CONTRAST,
    ])


def detect_markers(image: np.ndarray, n_markers: int = 4) -> np.ndarray:
    """(n, 2) pixel coordinates (u, v) of the marker centroids, pixel centres at +0.5.

    Raises FeatureError naming the markers that are not visible.
    """
    if image.ndim != 3 or image.shape[2] < 3:
        raise FeatureError(f"expected an (H, W, 3) RGB image, got shape {image.shape}")
    if not 1 <= n_markers <= 4:
        raise FeatureError(f"the target has 4 colour-coded markers at most, asked for {n_markers}")
    masks = marker_masks(image)[:n_markers]
    out = np.empty((n_markers, 2))
    missing = []
    for i, mask in enumerate(masks):
        rows, cols = np.nonzero(mask)
        if rows.size < MIN_MARKER_PIXELS:
            missing.append(i)
            continue
        out[i] = cols.mean() + 0.5, rows.mean() + 0.5
    if missing:
        raise FeatureError(f"corner marker(s) {missing} not visible in the image")
    return out
