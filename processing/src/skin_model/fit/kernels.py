"""numba kernels of the specular fit: Eq. 14 as a one-dimensional search.

Every geometric factor of Eqs. 11-13 is independent of the lobe parameters,
and ``rho_s`` enters linearly. Writing one sample ``k`` of a lumitexel as::

    y_k = fs_k cos(theta_i,k)                            (measured, Eq. 14)
    fsM_k cos(theta_i,k) = rho_s * A_k * s(lam) * exp(-lam q_k)

with ``lam = 1/m^2, s = 1/m^2, A = P cos_i, q = tan^2 delta`` (Torrance-
Sparrow, Eqs. 12-13) or ``lam = n, s = n + 2, A = cos_i / (2 pi),
q = -log cos delta`` (Blinn-Phong, Eq. 11), the weighted sum of squares of
Eq. 14 is, with ``e_k = exp(-lam (q_k - q_min))``::

    S(rho_s, lam) = Syy - 2 rho' Sya + rho'^2 Saa,
    Sya = sum w A y e,   Saa = sum w A^2 e^2,   rho' = rho_s s exp(-lam q_min).

For fixed ``lam`` the minimum over ``rho_s >= 0`` is closed form
(``rho' = max(Sya, 0) / Saa``) and leaves ``Syy - max(Sya, 0)^2 / Saa``, so
only ``x = log m`` (or ``log n``) is searched: a coarse grid over the bounds,
then a safeguarded Newton ascent of ``G = log(Sya^2 / Saa)`` (analytic first
and second derivatives from the same exponentials) inside the two grid cells
around the best node, started at the vertex of the parabola through the
three nodes. The shift by ``q_min`` makes every ``e_k <= 1`` (no overflow
at ``m = 0.01`` or ``n = 10^4``). The sums use the vectorisable
:func:`~skin_model.fit.fast_exp.exp_neg`; before the Newton search, samples
with ``lam (q_k - q_min) > EXP_CUTOFF = 64`` everywhere in the bracket
(``e_k < 1.6e-28``) are dropped from the working set.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
.. [Ngan 2005] A. Ngan, F. Durand, W. Matusik, "Experimental analysis of
   BRDF models", EGSR 2005.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..brdf.blinn_phong import bp_exponent_base
from ..brdf.geometry import local_cosines
from ..brdf.torrance_sparrow import ts_factors
from .fast_exp import FAST, Z_MAX, exp_neg
from .result import FitStatus

MODEL_TS = 0
MODEL_BP = 1
EXP_CUTOFF = Z_MAX
_FITTED = int(FitStatus.FITTED)
_TOO_FEW_SAMPLES = int(FitStatus.TOO_FEW_SAMPLES)
_NO_HIGHLIGHT = int(FitStatus.NO_HIGHLIGHT)
_ILL_CONDITIONED = int(FitStatus.ILL_CONDITIONED)


@njit(cache=True)
def sample_terms(model, n, wi, wo, i, k, eta, cos_max):
    """``(A, q, cos_i)`` of sample ``k`` of lumitexel ``i``; ``A = 0`` if Eq. 14 gives it weight 0."""
    # scalar indexing: array views per sample would triple the cost of this step
    cos_i, cos_o, cos_d, cos_h = local_cosines(n[i, 0], n[i, 1], n[i, 2], wi[i, k, 0], wi[i, k, 1],
                                               wi[i, k, 2], wo[i, k, 0], wo[i, k, 1], wo[i, k, 2])
    # Weyrich 2006, Eq. 14: w = 0 for theta_i or theta_o beyond the cut-off
    if cos_i < cos_max or cos_o < cos_max:
        return 0.0, 0.0, cos_i
    if model == MODEL_TS:
        p, t = ts_factors(cos_i, cos_o, cos_d, cos_h, eta)  # Eqs. 12-13
        return p * cos_i, t, cos_i
    q = bp_exponent_base(cos_i, cos_o, cos_d)  # Eq. 11
    return cos_i / (2.0 * math.pi), q, cos_i


@njit(cache=True)
def lam_of(model, x):
    """Exponent scale ``lam`` for the search variable ``x`` (log m or log n)."""
    return math.exp(-2.0 * x) if model == MODEL_TS else math.exp(x)


@njit(cache=True)
def log_scale(model, x):
    """``log s``: ``s = 1/m^2`` (Eq. 13) or ``s = n + 2`` (Eq. 11)."""
    return -2.0 * x if model == MODEL_TS else math.log(math.exp(x) + 2.0)


@njit(cache=True, fastmath=FAST)
def sums(model, u, v, q, count, x):
    """``(Sya, Saa)`` at ``x`` over the first ``count`` samples; ``u = A y``, ``v = A^2``."""
    lam = lam_of(model, x)
    s_ya = 0.0
    s_aa = 0.0
    for k in range(count):  # branch-free, so that LLVM vectorises exp_neg
        e = exp_neg(lam * q[k])
        s_ya += u[k] * e
        s_aa += v[k] * e * e
    return s_ya, s_aa


@njit(cache=True)
def objective(model, u, v, q, count, x):
    """``-max(Sya, 0)^2 / Saa``: Eq. 14's sum of squares minus ``Syy``."""
    s_ya, s_aa = sums(model, u, v, q, count, x)
    if s_ya <= 0.0 or s_aa <= 0.0:
        return 0.0
    return -s_ya * s_ya / s_aa


@njit(cache=True, fastmath=FAST)
def log_gain(model, u, v, q, count, x):
    """``G = log(Sya^2 / Saa)`` and its first two derivatives in ``x``.

    ``G`` is what the closed-form ``rho_s`` removes from Eq. 14's sum of
    squares (in log form); it is maximised. Returns ``(G, dG, d2G, ok)``
    with ``ok = False`` where ``Sya <= 0`` (no positive lobe at ``x``).
    """
    lam = lam_of(model, x)
    s0 = 0.0  # sum u e
    s1 = 0.0  # sum u q e
    s2 = 0.0  # sum u q^2 e
    t0 = 0.0  # sum v e^2
    t1 = 0.0  # sum v q e^2
    t2 = 0.0  # sum v q^2 e^2
    for k in range(count):
        qk = q[k]
        e = exp_neg(lam * qk)
        ue = u[k] * e
        ve = v[k] * e * e
        s0 += ue
        s1 += ue * qk
        s2 += ue * qk * qk
        t0 += ve
        t1 += ve * qk
        t2 += ve * qk * qk
    if s0 <= 0.0 or t0 <= 0.0:
        return 0.0, 0.0, 0.0, False
    # derivatives in lam: dSya = -s1, d2Sya = s2, dSaa = -2 t1, d2Saa = 4 t2
    g_l = -2.0 * s1 / s0 + 2.0 * t1 / t0
    g_ll = 2.0 * (s2 / s0 - (s1 / s0) ** 2) - (4.0 * t2 / t0 - (2.0 * t1 / t0) ** 2)
    # chain rule to x: lam = exp(-2x) (TS) or exp(x) (BP)
    if model == MODEL_TS:
        l_x, l_xx = -2.0 * lam, 4.0 * lam
    else:
        l_x, l_xx = lam, lam
    g = 2.0 * math.log(s0) - math.log(t0)
    return g, g_l * l_x, g_ll * l_x * l_x + g_l * l_xx, True


@njit(cache=True)
def newton(model, u, v, q, count, x, a, b, xtol, maxiter):
    """Safeguarded Newton ascent of :func:`log_gain` in ``[a, b]`` from ``x``.

    ``x`` must have ``Sya > 0`` (the best grid node does). Each step is a
    Newton step where ``G`` is concave and inside the bracket, else a
    bisection towards the uphill side; the bracket shrinks every step.
    """
    x_good = x
    for _ in range(maxiter):
        g, d1, d2, ok = log_gain(model, u, v, q, count, x)
        if not ok:  # stepped out of the positive lobe: back off towards the last good point
            if abs(x - x_good) < xtol:
                return x_good
            x = 0.5 * (x + x_good)
            continue
        x_good = x
        if d1 > 0.0:
            a = x
        else:
            b = x
        x_new = x - d1 / d2 if d2 < 0.0 else 0.5 * (a + b)
        if not a < x_new < b:
            x_new = 0.5 * (a + b)
        if abs(x_new - x) < xtol or b - a < xtol:
            return x_new
        x = x_new
    return x_good


@njit(cache=True)
def search(model, u, v, q, count, x_lo, x_hi, n_grid, xtol):
    """Grid, then a local search over ``[x_lo, x_hi]``.

    Returns ``(x, Sya, Saa, at_bound)``; ``Sya <= 0`` means no positive lobe
    anywhere on the grid. Reorders the first ``count`` entries of ``u, v, q``.
    """
    step = (x_hi - x_lo) / (n_grid - 1)
    f_grid = np.empty(n_grid)
    j_best = 0
    for j in range(n_grid):
        f_grid[j] = objective(model, u, v, q, count, x_lo + j * step)
        if f_grid[j] < f_grid[j_best]:
            j_best = j
    f_best = f_grid[j_best]
    x_grid = x_lo + j_best * step
    if f_best >= 0.0:
        s_ya, s_aa = sums(model, u, v, q, count, x_grid)
        return x_grid, s_ya, s_aa, False
    a = x_lo + max(j_best - 1, 0) * step
    b = x_lo + min(j_best + 1, n_grid - 1) * step
    # The local search only needs the samples that matter somewhere in [a, b]:
    # the smallest lam in the bracket bounds every other sample's exponent.
    lam_min = min(lam_of(model, a), lam_of(model, b))
    kept = 0
    for k in range(count):
        if lam_min * q[k] <= EXP_CUTOFF:
            u[kept] = u[k]
            v[kept] = v[k]
            q[kept] = q[k]
            kept += 1
    x_start = x_grid
    if 0 < j_best < n_grid - 1 and f_grid[j_best - 1] < 0.0 and f_grid[j_best + 1] < 0.0:
        # vertex of the parabola through log(-f) at the three nodes
        g_m = math.log(-f_grid[j_best - 1])
        g_0 = math.log(-f_best)
        g_p = math.log(-f_grid[j_best + 1])
        curv = g_m - 2.0 * g_0 + g_p
        if curv < 0.0:
            x_start = x_grid + 0.5 * step * (g_m - g_p) / curv
    x = newton(model, u, v, q, kept, x_start, a, b, xtol, 50)
    s_ya, s_aa = sums(model, u, v, q, kept, x)
    if not (s_ya > 0.0 and -s_ya * s_ya / s_aa <= f_best):  # never worse than the grid
        x = x_grid
        s_ya, s_aa = sums(model, u, v, q, kept, x)
    at_bound = (x - x_lo) < 2.0 * xtol or (x_hi - x) < 2.0 * xtol
    return x, s_ya, s_aa, at_bound


@njit(cache=True)
def sample_terms_flat(model, n, wi, wo, k, eta, cos_max):
    """:func:`sample_terms` of ragged sample ``k``: ``n``, ``wi``, ``wo`` of shape (S, 3)."""
    cos_i, cos_o, cos_d, cos_h = local_cosines(n[k, 0], n[k, 1], n[k, 2], wi[k, 0], wi[k, 1],
                                               wi[k, 2], wo[k, 0], wo[k, 1], wo[k, 2])
    if cos_i < cos_max or cos_o < cos_max:  # Weyrich 2006, Eq. 14: w = 0 beyond the cut-off
        return 0.0, 0.0, cos_i
    if model == MODEL_TS:
        p, t = ts_factors(cos_i, cos_o, cos_d, cos_h, eta)  # Eqs. 12-13
        return p * cos_i, t, cos_i
    q = bp_exponent_base(cos_i, cos_o, cos_d)  # Eq. 11
    return cos_i / (2.0 * math.pi), q, cos_i


@njit(parallel=True, cache=True, nogil=True)
def ragged_sample_terms(model, n, wi, wo, eta, cos_max, a, q, cos_i):
    """:func:`sample_terms_flat` of every ragged sample: ``a``, ``q``, ``cos_i`` of shape (S,), written.

    They depend on the geometry alone, not on ``fs``: a pass that fits the same lobe twice (before and
    after the albedo refinement) computes them once.
    """
    for k in prange(n.shape[0]):
        a[k], q[k], cos_i[k] = sample_terms_flat(model, n, wi, wo, k, eta, cos_max)


@njit(parallel=True, cache=True, nogil=True)
def ts_terms_from_geometry(cos_i, cos_o, ts_p, ts_t, cos_max, a, q, cos_i_out):
    """:func:`ragged_sample_terms` for Torrance-Sparrow from a pass's shared geometry (the same arithmetic)."""
    for k in prange(cos_i.shape[0]):
        ci = cos_i[k]
        cos_i_out[k] = ci
        if ci < cos_max or cos_o[k] < cos_max:  # Weyrich 2006, Eq. 14: w = 0 beyond the cut-off
            a[k] = 0.0
            q[k] = 0.0
        else:
            a[k] = ts_p[k] * ci
            q[k] = ts_t[k]


@njit(cache=True)
def put_sample(u, v, qq, count, a_k, q_k, y_k):
    """Store a weighted sample as entry ``count`` of the working set (``u = A y, v = A^2, q``); ``count + 1``."""
    u[count] = a_k * y_k
    v[count] = a_k * a_k
    qq[count] = q_k
    return count + 1


@njit(cache=True)
def fit_gathered(model, u, v, qq, count, s_yy, q_min, x_lo, x_hi, n_grid, xtol, min_samples, min_explained):
    """Eq. 14's fit of one lumitexel from its gathered weighted samples; ``(rho_s, shape, rms, status)``.

    ``u = A y``, ``v = A^2`` and ``q`` of the first ``count`` entries are the samples of weight > 0,
    ``s_yy = sum y^2`` over them, ``q_min`` their smallest ``q``. Reorders ``u, v, qq`` and shifts ``qq``.
    """
    if count < min_samples:
        return np.nan, np.nan, np.nan, _TOO_FEW_SAMPLES
    for k in range(count):
        qq[k] -= q_min
    x, s_ya, s_aa, at_bound = search(model, u, v, qq, count, x_lo, x_hi, n_grid, xtol)
    if s_ya <= 0.0 or s_aa <= 0.0 or s_yy <= 0.0:
        return 0.0, np.nan, math.sqrt(s_yy / count), _NO_HIGHLIGHT
    explained = s_ya * s_ya / s_aa
    rms = math.sqrt(max(s_yy - explained, 0.0) / count)
    # closed-form rho_s, undoing the q_min shift and the scale s
    log_rho = math.log(s_ya / s_aa) - log_scale(model, x) + lam_of(model, x) * q_min
    if at_bound or log_rho > 700.0:
        code = _ILL_CONDITIONED
    elif explained < min_explained * s_yy:
        code = _NO_HIGHLIGHT
    else:
        code = _FITTED
    return math.exp(min(log_rho, 700.0)), math.exp(x), rms, code  # rho_s, m or n


@njit(parallel=True, cache=True, nogil=True)
def fit_lumitexels(model, offsets, a, q, cos_i, fs, x_lo, x_hi, n_grid, xtol,
                   min_samples, min_explained, rho_s, shape, rms, status, n_used):
    """Fit every ragged lumitexel in parallel; writes the five output arrays of shape (V,).

    Parameters
    ----------
    model : int, :data:`MODEL_TS` or :data:`MODEL_BP`
    offsets : ndarray of shape (V + 1,) int64, lumitexel ``i``'s samples ``offsets[i]:offsets[i + 1]``
    a, q, cos_i : ndarray of shape (S,) float64
        Each sample's terms (:func:`ragged_sample_terms`: ``A = 0`` where Eq. 14 gives weight 0), from the
        normal *per sample* (a lumitexel's normal repeated, or per-view micro-normals) and the directions.
    fs : ndarray of shape (S,) float64, grey specular samples (Eq. 10); non-finite ones are skipped
    x_lo, x_hi, n_grid, xtol, min_samples, min_explained
        As :func:`skin_model.fit.fit_brdf` (``x`` = log m or log n bounds).
    rho_s, shape, rms : ndarray of shape (V,) float64, written
    status : ndarray of shape (V,) int8, written (:class:`FitStatus`)
    n_used : ndarray of shape (V,) int32, written
    """
    n_vert = offsets.shape[0] - 1
    for i in prange(n_vert):
        s0 = offsets[i]
        n_samp = offsets[i + 1] - s0
        u, v, qq = np.empty(n_samp), np.empty(n_samp), np.empty(n_samp)
        count, s_yy, q_min = 0, 0.0, np.inf
        for k in range(s0, s0 + n_samp):
            f_k = fs[k]
            if not math.isfinite(f_k):
                continue  # missing sample
            a_k = a[k]
            if a_k <= 0.0:
                continue
            y_k = f_k * cos_i[k]  # Weyrich 2006, Eq. 14: residual on fs cos(theta_i)
            s_yy += y_k * y_k
            q_min = min(q_min, q[k])
            count = put_sample(u, v, qq, count, a_k, q[k], y_k)
        n_used[i] = count
        rho_s[i], shape[i], rms[i], status[i] = fit_gathered(model, u, v, qq, count, s_yy, q_min, x_lo, x_hi,
                                                             n_grid, xtol, min_samples, min_explained)


@njit(parallel=True, cache=True, nogil=True)
def fit_dense_lumitexels(model, n, wi, wo, fs, eta, cos_max, x_lo, x_hi, n_grid, xtol,
                         min_samples, min_explained, rho_s, shape, rms, status, n_used):
    """:func:`fit_lumitexels` of dense lumitexels, each sample's terms computed where it is gathered.

    ``n`` (V, 3), ``wi, wo`` (V, K, 3), ``fs`` (V, K) with NaN for a missing sample. The terms are
    :func:`sample_terms`, the arithmetic of :func:`ragged_sample_terms`, so the fit is bit-identical to
    :func:`fit_lumitexels` on the same samples packed ragged; it only skips the packing and the (S,)
    term arrays, which cost more than the fit itself (``dome bench brdf``, docs/performance.md).
    """
    n_vert, n_samp = fs.shape
    for i in prange(n_vert):
        u, v, qq = np.empty(n_samp), np.empty(n_samp), np.empty(n_samp)
        count, s_yy, q_min = 0, 0.0, np.inf
        for k in range(n_samp):
            f_k = fs[i, k]
            if not math.isfinite(f_k):
                continue  # missing sample
            a_k, q_k, cos_i = sample_terms(model, n, wi, wo, i, k, eta, cos_max)
            if a_k <= 0.0:
                continue
            y_k = f_k * cos_i  # Weyrich 2006, Eq. 14: residual on fs cos(theta_i)
            s_yy += y_k * y_k
            q_min = min(q_min, q_k)
            count = put_sample(u, v, qq, count, a_k, q_k, y_k)
        n_used[i] = count
        rho_s[i], shape[i], rms[i], status[i] = fit_gathered(model, u, v, qq, count, s_yy, q_min, x_lo, x_hi,
                                                             n_grid, xtol, min_samples, min_explained)


@njit(parallel=True, cache=True, nogil=True)
def prepare_samples(model, n, wi, wo, fs, eta, cos_max, u, v, q):
    """Per-sample ``u = A y``, ``v = A^2``, ``q`` of shape (V, K); ``v = 0`` for unused samples."""
    n_vert, n_samp = fs.shape
    for i in prange(n_vert):
        for k in range(n_samp):
            f_k = fs[i, k]
            u[i, k] = 0.0
            v[i, k] = 0.0
            q[i, k] = 0.0
            if math.isfinite(f_k):
                a_k, q_k, cos_i = sample_terms(model, n, wi, wo, i, k, eta, cos_max)
                if a_k > 0.0:
                    u[i, k] = a_k * f_k * cos_i
                    v[i, k] = a_k * a_k
                    q[i, k] = q_k


SUM_BLOCK = 4096
# below this many samples the sums run on one thread: a parallel region per call (a uniform fit
# makes ~17 calls) costs more than it saves on a region's few 1e5 samples, and on a loaded machine
# each one can wait a scheduler time slice for a descheduled worker thread
PARALLEL_MIN_SAMPLES = 1 << 22


@njit(cache=True, fastmath=FAST)
def _block_sums(u, v, q, q_min, lam, b):
    """``(Sya, Saa)`` of block ``b``: one branch-free loop that LLVM vectorises (with :func:`exp_neg`)."""
    lo = b * SUM_BLOCK
    hi = min(lo + SUM_BLOCK, u.shape[0])
    s_ya = 0.0
    s_aa = 0.0
    for k in range(lo, hi):
        e = exp_neg(lam * (q[k] - q_min))
        s_ya += u[k] * e
        s_aa += v[k] * e * e
    return s_ya, s_aa


@njit(cache=True)
def _in_order(part_ya, part_aa):
    """The block sums added in block order (no fast-math: no reassociation)."""
    s_ya = 0.0
    s_aa = 0.0
    for b in range(part_ya.shape[0]):
        s_ya += part_ya[b]
        s_aa += part_aa[b]
    return s_ya, s_aa


@njit(parallel=True, cache=True)
def _sums_parallel(u, v, q, q_min, lam):
    n_blocks = (u.shape[0] + SUM_BLOCK - 1) // SUM_BLOCK
    part_ya = np.empty(n_blocks)
    part_aa = np.empty(n_blocks)
    for b in prange(n_blocks):
        part_ya[b], part_aa[b] = _block_sums(u, v, q, q_min, lam, b)
    return _in_order(part_ya, part_aa)


@njit(cache=True)
def _sums_serial(u, v, q, q_min, lam):
    n_blocks = (u.shape[0] + SUM_BLOCK - 1) // SUM_BLOCK
    part_ya = np.empty(n_blocks)
    part_aa = np.empty(n_blocks)
    for b in range(n_blocks):
        part_ya[b], part_aa[b] = _block_sums(u, v, q, q_min, lam, b)
    return _in_order(part_ya, part_aa)


def sums_all(model, u, v, q, q_min, x):
    """``(Sya, Saa)`` over all samples (uniform fit), shifted by ``q_min``; ``u, v, q`` flat (S,).

    Unused samples carry ``u = v = 0`` (and a finite ``q``), so they add nothing.
    The samples are summed in blocks of :data:`SUM_BLOCK` and the block sums
    then in order, on one thread below :data:`PARALLEL_MIN_SAMPLES` and in
    parallel above: the same blocks either way, so the result depends neither
    on the number of threads nor on the size threshold.
    """
    lam = lam_of(model, x)
    kernel = _sums_parallel if u.shape[0] >= PARALLEL_MIN_SAMPLES else _sums_serial
    return kernel(u, v, q, float(q_min), lam)
