"""Radiometry: the model that turns a camera's raw counts into linear radiance before Eq. 8.

One idea per module: :mod:`.response` (linearisation), :mod:`.vignetting`
(flat field), :mod:`.camera` (one camera's chain with black level and
saturation), :mod:`.colour` (crosstalk and the common colour space),
:mod:`.calibration_file` (``radiometry.json``, its schema), :mod:`.model`
(what processing applies).  The daily calibration fits the parameters
(:mod:`dome_calibration.radiometry`, :mod:`dome_calibration.colour`).
"""

from skin_model.radiometry.calibration_file import (RADIOMETRY_FILE, RADIOMETRY_SCHEMA, RadiometrySet,
                                                    read_radiometry)
from skin_model.radiometry.camera import CameraRadiometry
from skin_model.radiometry.model import RadianceModel

__all__ = ["RADIOMETRY_FILE", "RADIOMETRY_SCHEMA", "CameraRadiometry", "RadianceModel", "RadiometrySet",
           "read_radiometry"]
