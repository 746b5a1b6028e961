"""A decorrelated colour space common to two albedo maps (Heeger and Bergen 1995, Sec. 3.5).

Histogram matching treats the three colour channels independently, which is
only sound where they are uncorrelated.  Weyrich 2006, Sec. 8, therefore
"transform[s] the albedo map of each subject into a common and decorrelated
color space": the principal axes of the RGB values of both maps pooled
(source and target with equal weight), so that one orthonormal rotation
serves both and inverts exactly.

References
----------
.. [1] D. J. Heeger, J. R. Bergen, SIGGRAPH 1995, Sec. 3.5.
.. [2] T. Weyrich et al., SIGGRAPH 2006, Sec. 8.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ColourSpace", "common_colour_space"]


@dataclass(frozen=True)
class ColourSpace:
    """``y = (rgb - mean) @ axes``; the columns of ``axes`` are orthonormal.

    Attributes
    ----------
    mean : ndarray of shape (3,)
    axes : ndarray of shape (3, 3)
    """

    mean: np.ndarray
    axes: np.ndarray

    def forward(self, rgb: np.ndarray) -> np.ndarray:
        """(..., 3) RGB -> (..., 3) decorrelated, float32."""
        return ((np.asarray(rgb, np.float64) - self.mean) @ self.axes).astype(np.float32)

    def inverse(self, y: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`forward`."""
        return (np.asarray(y, np.float64) @ self.axes.T + self.mean).astype(np.float32)


def _pixels(rgb: np.ndarray, mask) -> np.ndarray:
    p = np.asarray(rgb, np.float64).reshape(-1, 3)
    if mask is not None:
        p = p[np.asarray(mask, bool).ravel()]
    return p[np.isfinite(p).all(axis=1)]


def common_colour_space(a: np.ndarray, b: np.ndarray, mask_a=None, mask_b=None) -> ColourSpace:
    """The PCA basis of the pooled, equally weighted RGB values of ``a`` and ``b``.

    Parameters
    ----------
    a, b : ndarray of shape (H, W, 3)
    mask_a, mask_b : ndarray of bool, shape (H, W), optional
        The texels that count (default: every finite one).
    """
    pa, pb = _pixels(a, mask_a), _pixels(b, mask_b)
    if len(pa) < 4 or len(pb) < 4:
        raise ValueError("too few finite texels to define a colour space")
    mean = 0.5 * (pa.mean(axis=0) + pb.mean(axis=0))
    da, db = pa - mean, pb - mean                     # second moments about the common mean
    cov = 0.5 * (da.T @ da / len(da) + db.T @ db / len(db))
    _, axes = np.linalg.eigh(cov)
    return ColourSpace(mean, axes[:, ::-1].copy())
