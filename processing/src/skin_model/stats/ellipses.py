"""Per-region PCA ellipses of the Torrance-Sparrow parameters (Weyrich 2006, Fig. 15).

"We computed a 2 x n matrix for each region, where n is the total number of
samples in that region for all subjects.  We then performed a Principal
Component Analysis (PCA) on each matrix.  The resulting eigenvectors and
eigenvalues are the directions and size of the ellipse axis, respectively.
The centers of the ellipses have been translated to the mean values."

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 7 and Fig. 15.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Ellipse", "pca_ellipse"]


@dataclass(frozen=True)
class Ellipse:
    """Mean, principal axes and variances of (rho_s, m) samples of one region.

    Attributes
    ----------
    mean : ndarray of shape (2,)
    axes : ndarray of shape (2, 2)
        Columns: unit eigenvectors, largest variance first.
    variances : ndarray of shape (2,)
        Eigenvalues, descending.
    n : int
        Samples used.
    """

    mean: np.ndarray
    axes: np.ndarray
    variances: np.ndarray
    n: int

    def outline(self, n_sigma: float = 1.0, n_points: int = 64) -> np.ndarray:
        """Points of the ``n_sigma`` ellipse, shape (n_points, 2), for plotting."""
        t = np.linspace(0.0, 2.0 * np.pi, n_points)
        circle = np.stack([np.cos(t), np.sin(t)], axis=1) * np.sqrt(self.variances) * n_sigma
        return self.mean + circle @ self.axes.T

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "axes": self.axes.tolist(),
                "variances": self.variances.tolist(), "n": self.n}


def pca_ellipse(samples: np.ndarray) -> Ellipse:
    """The PCA ellipse of ``samples`` (shape (n, 2): rho_s, m); non-finite rows are dropped.

    Raises
    ------
    ValueError
        Fewer than 3 finite samples.
    """
    s = np.asarray(samples, np.float64).reshape(-1, 2)
    s = s[np.isfinite(s).all(axis=1)]
    if len(s) < 3:
        raise ValueError(f"a PCA ellipse needs at least 3 samples, got {len(s)}")
    mean = s.mean(axis=0)
    cov = np.cov(s - mean, rowvar=False)
    var, axes = np.linalg.eigh(cov)
    order = np.argsort(var)[::-1]
    axes = axes[:, order]
    axes *= np.sign(axes[0:1, :] + (axes[0:1, :] == 0))       # a fixed orientation per axis
    return Ellipse(mean, axes, np.clip(var[order], 0.0, None), len(s))
