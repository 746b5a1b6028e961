"""Flat field: the lens's vignetting as a radial polynomial, which processing divides out.

A uniform radiance images to ``s V(r)`` with

    V(r) = 1 + k1 r^2 + k2 r^4 ,   r = |p - c| / (half-diagonal)

(``c`` the optical centre in pixels, rows and columns), the model of Goldman
and Chen 2005 fitted by the daily calibration to a diffuser flat field.
Dividing a linear image by ``V`` makes every pixel of a camera equally
sensitive, which Eq. 8 assumes: the lights' radiance was measured on the
Fluorilon target wherever it imaged, and a face pixel is anywhere else.

References
----------
.. [Goldman and Chen 2005] D. Goldman, J. Chen, "Vignette and exposure
   calibration and compensation", ICCV 2005.
"""

from __future__ import annotations

import numpy as np


def vignetting_model(shape_hw, centre_rc, k) -> np.ndarray:
    """Relative flat-field response V (H, W), 1 at the optical centre.

    Parameters
    ----------
    shape_hw : (int, int)
        Image height and width in pixels.
    centre_rc : (float, float)
        Optical centre (row, column) in pixels.
    k : (float, float)
        ``k1``, ``k2`` of ``1 + k1 r^2 + k2 r^4``.
    """
    h, w = (int(x) for x in shape_hw)
    rows, cols = np.mgrid[0:h, 0:w].astype(float)
    r2 = ((rows - centre_rc[0]) ** 2 + (cols - centre_rc[1]) ** 2) / (0.25 * (h * h + w * w))
    return 1.0 + k[0] * r2 + k[1] * r2 * r2


def is_flat(k) -> bool:
    """Whether the model is uniform (no vignetting to divide out)."""
    return not (k[0] or k[1])
