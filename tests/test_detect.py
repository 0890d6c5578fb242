import numpy as np
import pytest

from vsrun.errors import FeatureError
from vsrun.vision.detect import detect_markers


def disc_image(centres, radius=6.0, size=(120, 160)):
    colours = [(230, 20, 20), (20, 230, 20), (230, 230, 20), (230, 20, 230)]
    img = np.full((*size, 3), (25, 25, 150), dtype=np.uint8)  # the target face
    v, u = np.mgrid[0: size[0], 0: size[1]] + 0.5
    for (cu, cv), c in zip(centres, colours, strict=False):
        img[(u - cu) ** 2 + (v - cv) ** 2 <= radius**2] = c
    return img


def test_centroids_are_subpixel_disc_centres():
    centres = np.array([[20.3, 30.7], [120.5, 25.2], [110.1, 90.9], [30.8, 95.4]])
    np.testing.assert_allclose(detect_markers(disc_image(centres)), centres, atol=0.15)


def test_missing_marker_is_named():
    centres = np.array([[20.3, 30.7], [120.5, 25.2], [110.1, 90.9]])
    with pytest.raises(FeatureError, match=r"\[3\]"):
        detect_markers(disc_image(centres))


def test_bad_image():
    with pytest.raises(FeatureError, match="RGB"):
        detect_markers(np.zeros((10, 10)))
