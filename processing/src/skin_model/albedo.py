"""Diffuse albedo of each lumitexel as a stable minimum (Weyrich 2006, Sec. 5.2).

The paper assumes that surface (specular) reflection vanishes for some of the
observation angles of every lumitexel, so the total diffuse reflectance is
the largest ``alpha`` with ``alpha / pi`` below every Fresnel-normalised BRDF
sample::

    alpha(x_o) = min_i  pi fr(x_o, omega_o, omega_i) / (Ft(eta, omega_i) Ft(eta, omega_o))   (Eq. 9)

and the specular part left for the lobe fit is
``fs = fr - alpha / pi Ft(omega_i) Ft(omega_o)`` (Eq. 10). To reduce outliers
and motion artefacts the paper takes a *stable* minimum: grazing observations
are penalised and the ``k`` smallest values are discarded.

Here a sample's rank is its ratio times ``1 + grazing_penalty (sec theta - 1)``
with ``theta`` the larger of its two angles to the normal; samples beyond
``max_angle_deg`` (80 degrees, as Eq. 14) are not used. The returned value
is the *unpenalised* ratio of the sample ranked ``k_discard + 1``, so the
penalty only decides which sample is trusted, never scales ``alpha``.

Defaults and their reasons:

* ``grazing_penalty = 0.1``: the relative irradiance error of a normal that
  is off by ``d`` radians grows like ``tan(theta) d``; ``0.1 (sec - 1)`` is of
  that size for a normal error of ~5 degrees (photometric-stereo normals),
  i.e. a sample at 70 degrees must be ~19% lower to win over one at 0.
* ``k_discard = 5``: isolated outliers (registration, shadow-map edges,
  motion) are a few per lumitexel of ~900 samples.

Noise bias. A minimum of noisy samples is biased low: with ``M`` purely
diffuse samples of relative noise ``s`` the ``(k+1)``-th smallest lies about
``z s`` below the truth; for ``M = 700`` (a typical lumitexel), ``z = 3.1``
for the plain minimum, 2.4 for ``k = 5`` and 2.2 for ``k = 10`` without the
grazing penalty, and ~1.4 for the defaults (the penalty also re-ranks noisy
samples). Discarding more samples reduces the bias only slowly; callers with
noisy data should expect ``alpha`` low by one to three noise standard
deviations (tests/test_albedo.py measures it).

Layout. The kernel (:func:`albedo_kernel`) visits only the samples that
exist, in the ragged layout of :mod:`skin_model.pipeline.chunks` (per-vertex
``offsets``, samples ``(S, ...)``), one lumitexel per numba thread
iteration, and keeps the ``k_discard + 1`` smallest scores in a sorted
buffer (one comparison per sample once it is full) instead of sorting.
:func:`diffuse_albedo` takes the dense (V, K) arrays and packs their finite
samples; :func:`diffuse_albedo_ragged` takes the ragged arrays directly, with a
normal per *sample* (so a refit can use per-view micro-normals).

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .brdf.fresnel import ETA_SKIN, transmittance  # noqa: F401  (transmittance: re-exported)
from .sample_geometry import SampleGeometry, sample_geometry
from .ragged import dense_to_ragged




@njit(parallel=True, cache=True, nogil=True)
def albedo_kernel(offsets, cos_i, cos_o, ft_prod, fr, k_discard, grazing_penalty, cos_max, out):
    """Eq. 9's stable minimum of every lumitexel, over its existing samples only.

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64
        Lumitexel ``v``'s samples are ``offsets[v]:offsets[v + 1]``.
    cos_i, cos_o, ft_prod : ndarray of shape (S,) float64
        Each sample's cosines with its normal and ``Ft Ft`` (:class:`~skin_model.sample_geometry.SampleGeometry`).
    fr : ndarray of shape (S, C) float64
        BRDF samples; a non-finite channel value is skipped.
    k_discard, grazing_penalty, cos_max : int, float, float
        As :func:`diffuse_albedo` (``cos_max`` = cos of its ``max_angle_deg``, >= 1e-6).
    out : ndarray of shape (V, C) float64, written; NaN where ``k_discard`` or fewer usable.
    """
    V = offsets.shape[0] - 1
    C = fr.shape[1]
    kk = k_discard + 1
    for v in prange(V):
        score = np.empty((C, kk))
        ratio = np.empty((C, kk))
        count = np.zeros(C, np.int64)
        for j in range(offsets[v], offsets[v + 1]):
            c_min = min(cos_i[j], cos_o[j])
            if not c_min >= cos_max:                      # grazing (or NaN): not used
                continue
            ft = ft_prod[j]
            pen = 1.0 + grazing_penalty * (1.0 / c_min - 1.0)
            for c in range(C):
                f = fr[j, c]
                if not math.isfinite(f):
                    continue
                r = math.pi * f / ft                      # Weyrich 2006, Eq. 9
                sc = r * pen
                m = count[c]
                if m < kk:
                    pos = m
                    count[c] = m + 1
                elif sc < score[c, kk - 1]:
                    pos = kk - 1
                    count[c] = m + 1
                else:
                    count[c] = m + 1
                    continue
                while pos > 0 and score[c, pos - 1] > sc:  # insertion into the sorted buffer
                    score[c, pos] = score[c, pos - 1]
                    ratio[c, pos] = ratio[c, pos - 1]
                    pos -= 1
                score[c, pos] = sc
                ratio[c, pos] = r
        for c in range(C):
            out[v, c] = ratio[c, kk - 1] if count[c] >= kk else np.nan


def diffuse_albedo_ragged(offsets, n, wi, wo, fr, eta: float = ETA_SKIN, k_discard: int = 5,
                          grazing_penalty: float = 0.1, max_angle_deg: float = 80.0,
                          geometry: SampleGeometry | None = None) -> np.ndarray:
    """Eq. 9 on ragged lumitexels: ``offsets`` (V + 1,), per-sample ``n``, ``wi``, ``wo`` (S, 3), ``fr`` (S, C).

    Returns ``alpha`` (V, C) float64; see :func:`diffuse_albedo` for the parameters.
    ``geometry``: the samples' :func:`~skin_model.sample_geometry.sample_geometry` at ``eta``, if a pass
    has it already (``n``, ``wi``, ``wo`` are then not read).
    """
    fr = np.asarray(fr, dtype=np.float64)
    fr2 = fr[:, None] if fr.ndim == 1 else fr
    out = np.empty((len(offsets) - 1, fr2.shape[1]))
    geo = geometry if geometry is not None else sample_geometry(n, wi, wo, eta)
    if geo.eta != float(eta) or len(geo) != len(fr2):
        raise ValueError(f"the geometry is of {len(geo)} samples at eta {geo.eta}, not {len(fr2)} at {eta}")
    albedo_kernel(np.ascontiguousarray(offsets, np.int64), geo.cos_i, geo.cos_o, geo.ft,
                  np.ascontiguousarray(fr2), max(int(k_discard), 0), float(grazing_penalty),
                  max(math.cos(math.radians(max_angle_deg)), 1e-6), out)
    return out[:, 0] if fr.ndim == 1 else out


def diffuse_albedo(n, wi, wo, fr, eta: float = ETA_SKIN, k_discard: int = 5,
                   grazing_penalty: float = 0.1, max_angle_deg: float = 80.0) -> np.ndarray:
    """Stable-minimum diffuse albedo ``alpha`` of each lumitexel (Eq. 9).

    Parameters
    ----------
    n : array_like of shape (V, 3)
        Unit normal of each lumitexel.
    wi, wo : array_like of shape (V, K, 3)
        Unit incident and outgoing directions of each sample.
    fr : array_like of shape (V, K) or (V, K, C)
        BRDF samples (Eq. 8) in sr^-1, per colour channel if 3-D; NaN marks a
        missing sample.
    eta : float, default 1.38
        Relative index of refraction for the transmissive Fresnel terms.
    k_discard : int, default 5
        Number of smallest (penalised) ratios discarded.
    grazing_penalty : float, default 0.1
        Rank penalty ``1 + grazing_penalty (sec theta - 1)``; 0 disables it.
    max_angle_deg : float, default 80
        Samples with ``theta_i`` or ``theta_o`` beyond this are not used.

    Returns
    -------
    ndarray of shape (V,) or (V, C), float64
        ``alpha``; NaN where a lumitexel (channel) has ``k_discard`` or fewer
        usable samples.
    """
    fr = np.asarray(fr, dtype=np.float64)
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    if fr.ndim not in (2, 3) or wi.shape[:2] != fr.shape[:2] or wo.shape != wi.shape:
        raise ValueError(f"need wi, wo of shape (V, K, 3) and fr of shape (V, K[, C]); "
                         f"got {wi.shape}, {wo.shape}, {fr.shape}")
    grey = fr.ndim == 2
    offsets, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr[..., None] if grey else fr)
    alpha = diffuse_albedo_ragged(offsets, n_s, wi_s, wo_s, fr_s, eta, k_discard, grazing_penalty, max_angle_deg)
    return alpha[:, 0] if grey else alpha
