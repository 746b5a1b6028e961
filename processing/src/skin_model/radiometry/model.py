"""The radiometric model processing applies before Eq. 8: raw frames to linear radiance.

:class:`RadianceModel` binds a calibration set's radiometry to its lights:
per camera, the raw exposure bracket is linearised and merged
(:meth:`CameraRadiometry.hdr <skin_model.radiometry.camera.CameraRadiometry.hdr>`:
black level, response, saturation, flat field), then mapped into the
common colour space by ``A_c`` (:mod:`skin_model.radiometry.colour`); the
lights come back in the same space, so Eq. 8's ``L / E`` compares like with
like (Weyrich 2006, Sec. 5).  The HDR merge itself is
:func:`skin_model.hdr.merge_hdr`, called with the response as its lookup
table, so its contract (and its speed) are the merge's own.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5, Eq. 8.
"""

from __future__ import annotations

import numpy as np

from skin_model.errors import CalibrationError
from skin_model.io.calibration import LightCalibration
from skin_model.radiometry.calibration_file import RADIOMETRY_FILE, RadiometrySet
from skin_model.radiometry.colour import camera_matrices, lights_in_common_space


class RadianceModel:
    """Raw brackets to radiance in the common space, and the lights in that space.

    Parameters
    ----------
    radiometry : RadiometrySet
    lights : LightCalibration
        As fitted (reference camera's raw channels, per-camera gains).
    """

    def __init__(self, radiometry: RadiometrySet, lights: LightCalibration):
        ref = radiometry.reference_camera
        self.radiometry = radiometry
        self.matrices = camera_matrices(radiometry.colour_matrix, ref, lights.camera_gain)
        self.lights = lights_in_common_space(lights, radiometry.colour_matrix, ref)

    def levels(self, camera: str) -> tuple[float, float]:
        """Black level and saturation (raw DN) of ``camera``."""
        radio = self._camera(camera)
        return float(np.mean(radio.black_level)), float(radio.usable_max_dn)

    def _camera(self, camera: str):
        try:
            return self.radiometry.cameras[camera]
        except KeyError:
            raise CalibrationError(f"camera {camera} has no radiometry in {RADIOMETRY_FILE}; calibrate it "
                                   "with `dome calibrate cameras`") from None

    def radiance(self, camera: str, frames: np.ndarray, exposures_s) -> np.ndarray:
        """Radiance (H, W, 3) in the common space of a raw bracket (E, H, W, 3); NaN where unusable."""
        image = self._camera(camera).hdr(frames, exposures_s)
        a = self.matrices.get(camera)
        if a is None:
            return image
        return (image.astype(np.float64) @ a.T).astype(np.float32)   # L' = A_c L (colour.py)
