"""Colour: every camera's linear RGB, and the LEDs' radiance, in one common colour space.

A sensor's colour channels see each other's light (crosstalk ``C``, a 3x3
with rows near the unit vectors).  The daily calibration's colour step fits,
per camera ``c``, the 3x3 matrix ``M_c`` that maps its linear, flat-fielded
patch means of a colour chart under the work light to the chart's certified
reflectances (:mod:`dome_calibration.colour`).  With ``rgb_c = g_c C_c (rho * W)``
(gain ``g_c``, work light ``W``) the least-squares matrix is

    M_c = s diag(1/W) C_c^{-1} / g_c ,

the same diagonal for every camera.  The lights step measures each LED's
intensity ``I`` through the reference camera's raw channels
(``I = g_ref C_ref I_true``), and each camera's scalar gain.  Eq. 8 needs
``L`` and ``E`` in the same space with the crosstalk undone on both, for a
ratio of mixed channels is not the ratio of the channels:

    L' = M_c L_c ,   E' = M_ref E      so   L' / E' = (s/W) (f_r E_true) / ((s/W) E_true) = f_r .

``M_c`` carries camera ``c``'s gain, so the lights' per-camera gains are
replaced by 1.  A camera without a matrix (it could not see the chart) is
mapped with the reference camera's matrix over its measured gain,
``M_ref / g_c``, which assumes its crosstalk is the reference camera's.
A set without any colour matrix leaves colour as measured (the identity).
The beam polynomial is per channel; mixing channels with ``M_ref`` keeps it
as it is, exact where the channels' beams agree (they differ by well under
1 % over the face on the dome's LEDs, docs/calibration.md).

References
----------
.. [Finlayson 2015] G. Finlayson, M. Mackiewicz, A. Hurlbert, "Color
   correction using root-polynomial regression", IEEE TIP 24(5), 2015.
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Sec. 5, Eq. 8.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from skin_model.errors import CalibrationError
from skin_model.io.calibration import LightCalibration


def camera_matrices(colour_matrix: dict[str, np.ndarray], reference_camera: str | None,
                    camera_gain: dict[str, float]) -> dict[str, np.ndarray]:
    """The 3x3 ``A_c`` (camera linear RGB to the common space, gain included) of every camera with a gain.

    Parameters
    ----------
    colour_matrix : dict of str -> ndarray of shape (3, 3)
        ``M_c`` of the cameras that saw the chart.
    reference_camera : str or None
        The lights' reference camera.
    camera_gain : dict of str -> float
        The lights' relative gains.
    """
    if colour_matrix and reference_camera not in colour_matrix:
        raise CalibrationError(f"the radiometry has colour matrices but none for the reference camera "
                               f"{reference_camera}; run `dome calibrate daily` with the chart in view of it")
    base = colour_matrix.get(reference_camera, np.eye(3)) if colour_matrix else np.eye(3)
    return {c: np.asarray(colour_matrix[c], float) if c in colour_matrix else base / g
            for c, g in camera_gain.items()}


def lights_in_common_space(lights: LightCalibration, colour_matrix: dict[str, np.ndarray],
                           reference_camera: str | None) -> LightCalibration:
    """``lights`` with each LED's intensity mapped by ``M_ref`` and every camera gain 1 (module docstring)."""
    m_ref = colour_matrix.get(reference_camera, np.eye(3)) if colour_matrix else np.eye(3)
    intensity = {l: m_ref @ np.asarray(i, float) for l, i in lights.intensity.items()}
    bad = [l for l, i in intensity.items() if not np.all(i > 0)]
    if bad:
        raise CalibrationError(f"LEDs {bad[:5]} have a non-positive colour in the common space: the colour "
                               "matrix of the reference camera does not fit its lights; rerun the daily "
                               "calibration's camera steps (`dome calibrate cameras`)")
    return replace(lights, intensity=intensity, camera_gain={c: 1.0 for c in lights.camera_gain})
