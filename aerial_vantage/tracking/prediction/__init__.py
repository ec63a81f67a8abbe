"""Escape probabilities in 3-D (thesis section 5.4, eqs. 5.11-5.12):

:mod:`.heading`  the heading distribution and its mass over (θ, φ) boxes (eqs. 5.11-5.12)
:mod:`.patches`  the box a plane's gap zone subtends at the target (fig. 5.11b, eq. 3.21)
:mod:`.escape`   the probabilities over all escape surfaces, normalised
"""

from aerial_vantage.tracking.prediction.escape import (
    FOV_VIEWS,
    RANGE_SAMPLES,
    EscapeProbabilities,
    escape_probabilities,
    fov_exit_probability,
    fov_probability,
    range_probability,
)
from aerial_vantage.tracking.prediction.heading import (
    AZIMUTH_GAUSSIAN,
    AZIMUTH_MODELS,
    AZIMUTH_UNIFORM,
    SIGMA_UNKNOWN,
    HeadingModel,
    azimuth_mass,
    box_probability,
    heading_density,
    heading_model,
    zenith_mass,
)
from aerial_vantage.tracking.prediction.patches import patch_angles, patch_distance

__all__ = [
    "AZIMUTH_GAUSSIAN",
    "AZIMUTH_MODELS",
    "AZIMUTH_UNIFORM",
    "RANGE_SAMPLES",
    "SIGMA_UNKNOWN",
    "EscapeProbabilities",
    "HeadingModel",
    "azimuth_mass",
    "box_probability",
    "escape_probabilities",
    "FOV_VIEWS",
    "fov_exit_probability",
    "fov_probability",
    "heading_density",
    "heading_model",
    "patch_angles",
    "patch_distance",
    "range_probability",
    "zenith_mass",
]
