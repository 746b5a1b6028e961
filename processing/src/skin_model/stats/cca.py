"""Canonical correlation analysis of regional BRDF parameters against subject variables.

Weyrich 2006, Sec. 7 and Fig. 16: the regional averages of the
Torrance-Sparrow parameters of every subject (a 20 x 149 block of their
23 x 149 matrix M) are related to skin type, gender and age (the other 3
rows) by CCA (Hotelling 1936; Green et al. 1966).  CCA finds the projections
``a_k^T x`` and ``b_k^T y`` of the two sets with the largest correlation, then
the largest uncorrelated with those, and so on: the *principal* (canonical)
correlations, 0.768 and 0.585 in the paper.  The *direct* correlation of one
variable is the canonical correlation of the parameters with that variable
alone, i.e. its multiple correlation on all parameters (0.766 skin type,
0.573 gender, 0.537 age).

Computed in the numerically stable way (Björck and Golub 1973): centre both
sets, take thin QR factors ``X = Q_x R_x``, ``Y = Q_y R_y``; the singular
values of ``Q_x^T Q_y`` are the canonical correlations, and its singular
vectors, mapped back through ``R^-1``, the weights.  Rank-deficient columns
(a constant variable, more parameters than subjects) are dropped by a
column-pivoted rank test first.

With few subjects per parameter the sample canonical correlations are biased
upwards (they reach 1 when the subjects are no more than the parameters), so
the first correlation is reported with a bootstrap interval over subjects.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 7 and Fig. 16.
.. [2] H. Hotelling, "Relations between two sets of variates", Biometrika 28, 1936.
.. [3] A. Björck, G. H. Golub, "Numerical methods for computing angles between
   linear subspaces", Math. Comp. 27, 1973.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

__all__ = ["CCAResult", "canonical_correlation", "direct_correlations", "bootstrap_first"]


@dataclass(frozen=True)
class CCAResult:
    """Canonical correlations of two sets of variables over the same subjects.

    Attributes
    ----------
    correlations : ndarray of shape (K,)
        Descending, in [0, 1]; K = min(rank X, rank Y).
    x_weights : ndarray of shape (P, K)
        Columns a_k (zero for columns of X dropped as dependent).
    y_weights : ndarray of shape (Q, K)
    x_scores, y_scores : ndarray of shape (N, K)
        The canonical variates of each subject (unit variance), for Fig. 16's scatter.
    """

    correlations: np.ndarray
    x_weights: np.ndarray
    y_weights: np.ndarray
    x_scores: np.ndarray
    y_scores: np.ndarray


def _basis(a: np.ndarray, tol: float):
    """Orthonormal basis of the centred columns of ``a``, R and the kept columns."""
    q, r, piv = scipy.linalg.qr(a, mode="economic", pivoting=True)
    d = np.abs(np.diag(r))
    rank = int(np.sum(d > tol * max(d[0], 1e-300))) if d.size else 0
    return q[:, :rank], r[:rank, :rank], piv[:rank]


def canonical_correlation(x: np.ndarray, y: np.ndarray, tol: float = 1e-10) -> CCAResult:
    """CCA of ``x`` (shape (N, P)) and ``y`` (shape (N, Q)), rows the same subjects.

    Raises
    ------
    ValueError
        Different subject counts, fewer than 3 subjects, non-finite values, or a
        set with no varying column.
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if y.ndim == 1:
        y = y[:, None]
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"{x.shape[0]} subjects in x but {y.shape[0]} in y")
    n = x.shape[0]
    if n < 3:
        raise ValueError(f"CCA needs at least 3 subjects, got {n}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("CCA needs finite values: drop or fill subjects with missing regions")
    xc, yc = x - x.mean(axis=0), y - y.mean(axis=0)
    qx, rx, px = _basis(xc, tol)
    qy, ry, py = _basis(yc, tol)
    if qx.shape[1] == 0 or qy.shape[1] == 0:
        raise ValueError("one of the sets has no varying column")
    u, s, vt = np.linalg.svd(qx.T @ qy, full_matrices=False)
    k = min(qx.shape[1], qy.shape[1])
    scale = np.sqrt(n - 1)
    wx = np.zeros((x.shape[1], k))
    wy = np.zeros((y.shape[1], k))
    wx[px] = scipy.linalg.solve_triangular(rx, u[:, :k]) * scale
    wy[py] = scipy.linalg.solve_triangular(ry, vt.T[:, :k]) * scale
    return CCAResult(np.clip(s[:k], 0.0, 1.0), wx, wy, xc @ wx, yc @ wy)


def direct_correlations(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """For each column of ``y``, its canonical (multiple) correlation with all of ``x``."""
    y = np.asarray(y, np.float64)
    y = y[:, None] if y.ndim == 1 else y
    return np.array([canonical_correlation(x, y[:, j]).correlations[0] for j in range(y.shape[1])])


def bootstrap_first(x: np.ndarray, y: np.ndarray, n_boot: int = 1000, level: float = 0.95,
                    rng=None) -> tuple[float, float, float]:
    """(estimate, low, high): the first canonical correlation and its percentile
    bootstrap interval over subjects resampled with replacement."""
    rng = rng if rng is not None else np.random.default_rng(0)
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    est = canonical_correlation(x, y).correlations[0]
    n = x.shape[0]
    draws = []
    for _ in range(n_boot):
        idx = rng.integers(0, n, n)
        try:
            draws.append(canonical_correlation(x[idx], y[idx]).correlations[0])
        except ValueError:          # a resample in which a variable does not vary
            continue
    if not draws:
        raise ValueError("no bootstrap resample had varying variables")
    lo, hi = np.quantile(draws, [(1 - level) / 2, (1 + level) / 2])
    return float(est), float(lo), float(hi)
