"""vsrun.vision: pinhole camera, image moments, moment features and interaction-matrix estimates.

Paper: Sadeghian, Villani, Kamranian, Karami, "Visual servoing with safe interaction using Image
Moments" — eqs. (3), (5)–(19), (23), (29), (30); moment rows after Chaumette 2004, invariants after
Tahri & Chaumette 2005.
"""

# first: the sets of its own module register before the names below are bound
import vsrun.vision.features_tc  # noqa: F401  (registers the sets tc and tc_points)
from vsrun.vision.camera import PinholeCamera, point_interaction_matrix
from vsrun.vision.estimator import DEPTH_SOURCES, ESTIMATOR_MODES, InteractionEstimator
from vsrun.vision.features import (
    FEATURE_SET_NAMES,
    FeatureSet,
    FeatureValue,
    evaluate,
    get_feature_set,
)
from vsrun.vision.moments import (
    Moments,
    image_moments,
    point_moments,
    polygon_moments,
)

__all__ = [
    "PinholeCamera",
    "point_interaction_matrix",
    "Moments",
    "point_moments",
    "polygon_moments",
    "image_moments",
    "FeatureValue",
    "FeatureSet",
    "FEATURE_SET_NAMES",
    "get_feature_set",
    "evaluate",
    "InteractionEstimator",
    "ESTIMATOR_MODES",
    "DEPTH_SOURCES",
]
