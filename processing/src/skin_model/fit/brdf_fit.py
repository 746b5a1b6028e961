"""Specular BRDF fit of each lumitexel (Weyrich 2006, Sec. 5.3, Eq. 14).

The paper minimises, per lumitexel and with sequential quadratic programming,
the error of Eq. 14 between the grey specular samples ``fs`` (Eq. 10) and a
lobe ``fsM`` (Blinn-Phong, Eq. 11, or Torrance-Sparrow, Eq. 12)::

    E(p) = sqrt( sum w [fs cos(theta_i) - fsM(p) cos(theta_i)]^2 / sum w )

with ``w = 0`` for samples with ``theta_i`` or ``theta_o`` beyond 80 degrees.
Here the same objective and bounds are minimised exactly, but by exploiting
its structure (see :mod:`skin_model.fit.kernels`): ``rho_s`` has a closed
form for each shape parameter, so the fit is a bounded one-dimensional search
in ``log m`` (or ``log n``), run in numba over all lumitexels in parallel.
This is ~100-1000x faster than per-lumitexel SLSQP at equal error
(``dome bench brdf`` measures it).

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
.. [Ngan 2005] A. Ngan, F. Durand, W. Matusik, "Experimental analysis of
   BRDF models", EGSR 2005 (the fitting procedure the paper follows).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from ..brdf.fresnel import ETA_SKIN
from . import kernels
from .result import BrdfFit, FitStatus

MODELS = {"torrance_sparrow": kernels.MODEL_TS, "blinn_phong": kernels.MODEL_BP}
_Z = np.array([0.0, 0.0, 1.0])


def to_sample_frames(n, wi, wo):
    """Per-sample normals (V, K, 3) as one normal per lumitexel, for kernels that take (V, 3).

    Eqs. 11-14 depend on the directions only through their cosines with the
    normal and with each other, which a rotation keeps.  Each sample's
    ``wi`` and ``wo`` are rotated by the smallest rotation taking its own
    normal onto +z (Rodrigues), and +z is every lumitexel's normal: the
    kernels then evaluate exactly the per-sample geometry.  A sample whose
    normal is NaN, or faces -z within 1e-9, keeps NaN directions (missing).

    Returns
    -------
    n : ndarray of shape (V, 3), all +z
    wi, wo : ndarray of shape (V, K, 3)
    """
    n = np.asarray(n, dtype=np.float64)
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    c = n[..., 2:3]
    k = np.stack([n[..., 1], -n[..., 0], np.zeros_like(n[..., 0])], axis=-1)   # n x z
    ok = np.isfinite(c) & (c > -1.0 + 1e-9)
    inv = np.where(ok, 1.0 / np.where(ok, 1.0 + c, 1.0), np.nan)

    def rot(x):   # R x = c x + k x x + k (k . x) / (1 + c): rotation of n onto z
        return c * x + np.cross(k, x) + k * np.sum(k * x, axis=-1, keepdims=True) * inv

    return np.broadcast_to(_Z, (n.shape[0], 3)), rot(wi), rot(wo)
DEFAULT_BOUNDS = {"torrance_sparrow": (0.01, 2.0), "blinn_phong": (1.0, 1.0e4)}


def _inputs(n, wi, wo, fs, model, bounds, max_angle_deg):
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}")
    fs = np.ascontiguousarray(fs, dtype=np.float64)
    if fs.ndim != 2:
        raise ValueError(f"fs must have shape (V, K) (grey specular samples), got {fs.shape}")
    n_vert, n_samp = fs.shape
    n = np.ascontiguousarray(np.broadcast_to(np.asarray(n, dtype=np.float64), (n_vert, 3)))
    wi = np.ascontiguousarray(np.broadcast_to(np.asarray(wi, dtype=np.float64), (n_vert, n_samp, 3)))
    wo = np.ascontiguousarray(np.broadcast_to(np.asarray(wo, dtype=np.float64), (n_vert, n_samp, 3)))
    lo, hi = DEFAULT_BOUNDS[model] if bounds is None else bounds
    if not 0.0 < lo < hi:
        raise ValueError(f"bounds must satisfy 0 < low < high, got {(lo, hi)}")
    if not 0.0 <= max_angle_deg < 90.0:
        raise ValueError(f"max_angle_deg must be in [0, 90), got {max_angle_deg}")
    cos_max = math.cos(math.radians(max_angle_deg))
    return n, wi, wo, fs, MODELS[model], math.log(lo), math.log(hi), cos_max


def fit_brdf(n, wi, wo, fs, model: str = "torrance_sparrow", eta: float = ETA_SKIN, *,
             max_angle_deg: float = 80.0, bounds=None, min_samples: int = 20,
             min_explained: float = 0.05, n_grid: int = 8, xtol: float = 1e-4) -> BrdfFit:
    """Fit a specular lobe to every lumitexel by minimising Eq. 14.

    Parameters
    ----------
    n : array_like of shape (V, 3) or (V, K, 3)
        Unit normal of each lumitexel, or of each sample (the paper fits with
        the per-view micro-normals, Sec. 5.3; see :func:`to_sample_frames`).
    wi, wo : array_like of shape (V, K, 3)
        Unit incident (light) and outgoing (camera) direction of each sample.
    fs : array_like of shape (V, K)
        Grey specular BRDF samples (Eq. 10) in sr^-1; NaN marks a missing
        sample. Negative values (noise after the diffuse subtraction) are kept.
    model : {"torrance_sparrow", "blinn_phong"}
        The lobe of Eq. 12 (parameters ``rho_s, m``) or Eq. 11 (``rho_s, exponent``).
    eta : float, default 1.38
        Relative index of refraction for ``Fr`` in Eq. 12.
    max_angle_deg : float, default 80
        Samples with ``theta_i`` or ``theta_o`` beyond this get weight 0 (Eq. 14).
    bounds : (float, float), optional
        Bounds of ``m`` (default (0.01, 2)) or ``exponent`` (default (1, 1e4));
        ``rho_s >= 0`` always.
    min_samples : int, default 20
        Fewer weighted samples give ``TOO_FEW_SAMPLES``.
    min_explained : float, default 0.05
        The lobe must explain this fraction of ``sum w (fs cos theta_i)^2``
        or the lumitexel is ``NO_HIGHLIGHT``. Pure noise explains about
        ``3 / K`` by chance, so 5% is far above chance for ``K >= 100``.
    n_grid : int, default 8
        Nodes of the coarse log-spaced grid over the bounds (a factor 2.1
        apart in ``m``, 3.7 in ``exponent``). The grid only brackets the
        optimum for the Newton search; on synthetic lumitexels from 3% to
        20% noise, 6 nodes already found the same optimum as 200.
    xtol : float, default 1e-4
        Absolute tolerance of the Newton search in ``log m`` / ``log n``
        (0.01% relative; far below the noise of any measured lumitexel).

    Returns
    -------
    BrdfFit
        Arrays of shape (V,): ``rho_s``, ``m`` or ``exponent``, ``rms`` (Eq. 14
        at the optimum), ``status`` (:class:`FitStatus`), ``n_samples``.
    """
    if np.ndim(n) == 3:
        n, wi, wo = to_sample_frames(n, wi, wo)
        fs = np.where(np.isfinite(wi[..., 0]) & np.isfinite(wo[..., 0]), fs, np.nan)
    n, wi, wo, fs, code, x_lo, x_hi, cos_max = _inputs(n, wi, wo, fs, model, bounds, max_angle_deg)
    if n_grid < 3:
        raise ValueError(f"n_grid must be at least 3, got {n_grid}")
    # the dense kernel computes each sample's terms where it gathers them: packing the samples ragged
    # first (dense_to_ragged, then lobe_terms) made this call 2.4x slower for the same numbers
    n_vert = fs.shape[0]
    rho_s, shape, rms = np.empty(n_vert), np.empty(n_vert), np.empty(n_vert)
    status = np.empty(n_vert, dtype=np.int8)
    n_used = np.empty(n_vert, dtype=np.int32)
    kernels.fit_dense_lumitexels(code, n, wi, wo, fs, float(eta), cos_max, x_lo, x_hi, int(n_grid), float(xtol),
                                 int(max(min_samples, 1)), float(min_explained), rho_s, shape, rms, status, n_used)
    return BrdfFit(model, rho_s, shape, rms, status, n_used)


def lobe_terms(n, wi, wo, model: str = "torrance_sparrow", eta: float = ETA_SKIN,
               max_angle_deg: float = 80.0, geometry=None) -> tuple:
    """The geometric terms ``(A, q, cos_i)`` (S,) of Eq. 14 for every ragged sample (``kernels`` module docstring).

    They do not depend on the samples' values, so fits of the same lobe on the same normals
    (:func:`fit_brdf_ragged`'s ``terms``) share them.

    Parameters
    ----------
    n, wi, wo : array_like of shape (S, 3)
        Normal per sample and the directions.
    model, eta, max_angle_deg
        As :func:`fit_brdf`.
    geometry : SampleGeometry, optional
        For Torrance-Sparrow: the samples' :func:`~skin_model.sample_geometry.sample_geometry` at ``eta``,
        if the pass has it (``n``, ``wi``, ``wo`` are then not read).
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}")
    if not 0.0 <= max_angle_deg < 90.0:
        raise ValueError(f"max_angle_deg must be in [0, 90), got {max_angle_deg}")
    cos_max = math.cos(math.radians(max_angle_deg))
    if geometry is not None and model == "torrance_sparrow":
        if geometry.eta != float(eta):
            raise ValueError(f"the geometry is at eta {geometry.eta}, the fit at {eta}")
        S = len(geometry)
        a, q, cos_i = np.empty(S), np.empty(S), np.empty(S)
        kernels.ts_terms_from_geometry(geometry.cos_i, geometry.cos_o, geometry.ts_p, geometry.ts_t, cos_max,
                                       a, q, cos_i)
        return model, float(eta), float(max_angle_deg), a, q, cos_i
    n = np.ascontiguousarray(n, np.float64)
    S = len(n)
    a, q, cos_i = np.empty(S), np.empty(S), np.empty(S)
    kernels.ragged_sample_terms(MODELS[model], n, np.ascontiguousarray(wi, np.float64),
                                np.ascontiguousarray(wo, np.float64), float(eta), cos_max, a, q, cos_i)
    return model, float(eta), float(max_angle_deg), a, q, cos_i


def fit_brdf_ragged(offsets, n, wi, wo, fs, model: str = "torrance_sparrow", eta: float = ETA_SKIN, *,
                    max_angle_deg: float = 80.0, bounds=None, min_samples: int = 20,
                    min_explained: float = 0.05, n_grid: int = 8, xtol: float = 1e-4, terms=None) -> BrdfFit:
    """:func:`fit_brdf` on ragged lumitexels (only the samples that exist).

    Parameters
    ----------
    offsets : array_like of shape (V + 1,)
        Lumitexel ``i``'s samples are ``offsets[i]:offsets[i + 1]``.
    n : array_like of shape (S, 3)
        Unit normal of each *sample*: the lumitexel's normal repeated, or a
        per-view micro-normal per sample.
    wi, wo : array_like of shape (S, 3)
    fs : array_like of shape (S,)
        Grey specular samples (Eq. 10); non-finite ones are skipped.
    model, eta, max_angle_deg, bounds, min_samples, min_explained, n_grid, xtol
        As :func:`fit_brdf`.
    terms : tuple, optional
        :func:`lobe_terms` of ``n, wi, wo`` for this ``model``, ``eta`` and ``max_angle_deg``, computed once
        for several fits (``n``, ``wi``, ``wo`` are then not read).

    Returns
    -------
    BrdfFit
        Arrays of shape (V,).
    """
    if model not in MODELS:
        raise ValueError(f"model must be one of {sorted(MODELS)}, got {model!r}")
    if n_grid < 3:
        raise ValueError(f"n_grid must be at least 3, got {n_grid}")
    lo, hi = DEFAULT_BOUNDS[model] if bounds is None else bounds
    if not 0.0 < lo < hi:
        raise ValueError(f"bounds must satisfy 0 < low < high, got {(lo, hi)}")
    if terms is None:
        terms = lobe_terms(n, wi, wo, model, eta, max_angle_deg)
    elif terms[:3] != (model, float(eta), float(max_angle_deg)):
        raise ValueError(f"terms are for {terms[:3]}, the fit for {(model, float(eta), float(max_angle_deg))}")
    a, q, cos_i = terms[3:]
    offsets = np.ascontiguousarray(offsets, dtype=np.int64)
    if len(a) != offsets[-1]:
        raise ValueError(f"terms have {len(a)} samples, the offsets {offsets[-1]}")
    n_vert = len(offsets) - 1
    rho_s = np.empty(n_vert)
    shape = np.empty(n_vert)
    rms = np.empty(n_vert)
    status = np.empty(n_vert, dtype=np.int8)
    n_used = np.empty(n_vert, dtype=np.int32)
    kernels.fit_lumitexels(MODELS[model], offsets, a, q, cos_i, np.ascontiguousarray(fs, np.float64),
                           math.log(lo), math.log(hi), int(n_grid), float(xtol), int(max(min_samples, 1)),
                           float(min_explained), rho_s, shape, rms, status, n_used)
    return BrdfFit(model, rho_s, shape, rms, status, n_used)


@dataclass
class UniformSamples:
    """Eq. 14's per-sample terms for spatially uniform fits, prepared once and sliced by lumitexel.

    ``u = A y``, ``v = A^2`` (0 for a sample of weight 0) and ``q`` of
    :mod:`skin_model.fit.kernels`, each of shape (V, K).  They depend on the
    samples only, not on the lobe, so one preparation serves the fit over
    all lumitexels and over any subset of them (a face region): rows
    ``rows`` of these arrays are exactly what preparing those lumitexels
    alone gives.
    """

    model: str
    code: int
    u: np.ndarray
    v: np.ndarray
    q: np.ndarray
    x_lo: float
    x_hi: float

    def take(self, rows: np.ndarray) -> "UniformSamples":
        """The lumitexels ``rows`` (an index array), in that order."""
        return UniformSamples(self.model, self.code, self.u[rows], self.v[rows], self.q[rows], self.x_lo, self.x_hi)


def prepare_uniform(n, wi, wo, fs, model: str = "torrance_sparrow", eta: float = ETA_SKIN, *,
                    max_angle_deg: float = 80.0, bounds=None) -> UniformSamples:
    """The per-sample terms of :func:`fit_brdf_uniform` (arguments as there), for :func:`fit_uniform_prepared`."""
    n, wi, wo, fs, code, x_lo, x_hi, cos_max = _inputs(n, wi, wo, fs, model, bounds, max_angle_deg)
    u = np.empty_like(fs)
    v = np.empty_like(fs)
    q = np.empty_like(fs)
    kernels.prepare_samples(code, n, wi, wo, fs, float(eta), cos_max, u, v, q)
    return UniformSamples(model, code, u, v, q, x_lo, x_hi)


def fit_brdf_uniform(n, wi, wo, fs, model: str = "torrance_sparrow", eta: float = ETA_SKIN, *,
                     max_angle_deg: float = 80.0, bounds=None, min_samples: int = 20,
                     n_grid: int = 8, xtol: float = 1e-4) -> BrdfFit:
    """Fit one spatially uniform lobe to all lumitexels (Fig. 7d of the paper).

    Eq. 14 is minimised over the union of all samples, each lumitexel with
    its own normal and directions.

    Parameters
    ----------
    n, wi, wo, fs, model, eta, max_angle_deg, bounds, min_samples, n_grid, xtol
        As in :func:`fit_brdf`; ``min_samples`` applies to the total.

    Returns
    -------
    BrdfFit
        Fields are 0-d arrays: one ``rho_s``, ``m`` / ``exponent``, ``rms``,
        ``status`` and the total ``n_samples``.
    """
    prepared = prepare_uniform(n, wi, wo, fs, model, eta, max_angle_deg=max_angle_deg, bounds=bounds)
    return fit_uniform_prepared(prepared, min_samples=min_samples, n_grid=n_grid, xtol=xtol)


def fit_uniform_prepared(samples: UniformSamples, rows=slice(None), *, min_samples: int = 20, n_grid: int = 8,
                         xtol: float = 1e-4) -> BrdfFit:
    """:func:`fit_brdf_uniform` over the lumitexels ``rows`` (a slice: no copy) of prepared samples.

    The same numbers as :func:`fit_brdf_uniform` on those lumitexels alone
    (the same arrays in the same order reach the same sums).
    """
    from scipy.optimize import minimize_scalar  # imported here: scipy.optimize takes ~1 s to import

    model, code, x_lo, x_hi = samples.model, samples.code, samples.x_lo, samples.x_hi
    u, v, q = (np.ascontiguousarray(a[rows]).reshape(-1) for a in (samples.u, samples.v, samples.q))
    used = v > 0.0
    count = int(np.count_nonzero(used))

    def result(rho, shape, rms, status):
        return BrdfFit(model, np.asarray(float(rho)), np.asarray(float(shape)),
                       np.asarray(float(rms)), np.asarray(status, dtype=np.int8),
                       np.asarray(count, dtype=np.int32))

    if count < max(min_samples, 1):
        return result(np.nan, np.nan, np.nan, FitStatus.TOO_FEW_SAMPLES)
    s_yy = float(np.sum(u[used] ** 2 / v[used]))  # (A y)^2 / A^2 = y^2
    q_min = float(q[used].min())
    seen = {}                                     # x -> sums: the optimum's are not computed twice

    def sums(x):
        if x not in seen:
            seen[x] = kernels.sums_all(code, u, v, q, q_min, x)
        return seen[x]

    def f(x):
        s_ya, s_aa = sums(x)
        return -s_ya * s_ya / s_aa if s_ya > 0.0 and s_aa > 0.0 else 0.0

    grid = np.linspace(x_lo, x_hi, n_grid)
    values = np.array([f(x) for x in grid])
    j = int(np.argmin(values))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, n_grid - 1)]
    best = minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": xtol})
    x = float(best.x) if best.fun <= values[j] else float(grid[j])
    s_ya, s_aa = sums(x)
    if s_ya <= 0.0 or s_aa <= 0.0:
        return result(0.0, np.nan, math.sqrt(s_yy / count), FitStatus.NO_HIGHLIGHT)
    log_rho = math.log(s_ya / s_aa) - kernels.log_scale(code, x) + kernels.lam_of(code, x) * q_min
    rms = math.sqrt(max(s_yy - s_ya * s_ya / s_aa, 0.0) / count)
    at_bound = x - x_lo < 2.0 * xtol or x_hi - x < 2.0 * xtol
    status = FitStatus.ILL_CONDITIONED if at_bound or log_rho > 700.0 else FitStatus.FITTED
    return result(math.exp(min(log_rho, 700.0)), math.exp(x), rms, status)
