"""Refining Eq. 9's albedo once the specular lobe is known.

Eq. 9 takes the albedo as the (stable) minimum of the Fresnel-normalised
samples, assuming some samples see no surface reflection at all.  A
Beckmann lobe of skin's roughness (m ~ 0.3-0.5) has no such samples: its
tail reaches every direction, so the minimum carries a little specular
light and the albedo comes out high.  The error is small in the albedo but
not in the lobe fitted to the remainder (Eq. 10): on the demo sphere, noise
free, an albedo 0.15 % high made the spatially uniform rho_s 4.6 % low and m
1.7 % low, because thousands of tail samples each lose a constant.

Given a fitted lobe, every sample's diffuse part can be estimated directly,

    alpha_k = pi (f_r,k - f_s(w_i,k, w_o,k; rho_s, m)) / (Ft(w_i,k) Ft(w_o,k)),

and its median over the samples whose predicted specular share is small is
an unbiased estimate of alpha (a minimum of noisy values is not).  Only
lumitexels whose lobe fit succeeded are refined; the others keep Eq. 9's
value.  ``dome process`` refines once by default; zero iterations is the
paper's procedure exactly.

The kernel (:func:`refine_kernel`) visits the ragged layout's existing
samples only, with a normal per sample (see :mod:`skin_model.ragged`).

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 9, 10, 12.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from skin_model.brdf.fresnel import ETA_SKIN
from skin_model.ragged import dense_to_ragged
from skin_model.sample_geometry import SampleGeometry, sample_geometry
from skin_model.select import median_inplace

# samples whose modelled specular is below this share of the diffuse part vote on alpha
MAX_SPECULAR_SHARE = 0.2
MIN_VOTERS = 5


@njit(parallel=True, cache=True, nogil=True)
def refine_kernel(offsets, cos_i, cos_o, ft_prod, ts_p, ts_t, fr, albedo, rho_s, m, fitted, out):
    """Median of the per-sample diffuse estimates of every fitted lumitexel (Eqs. 9-10, 12).

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64
    cos_i, cos_o, ft_prod, ts_p, ts_t : ndarray of shape (S,) float64, each sample's geometry at its
        normal (:class:`~skin_model.sample_geometry.SampleGeometry`)
    fr : ndarray of shape (S, C) float64; a sample votes only if all channels are finite
    albedo : ndarray of shape (V, C), Eq. 9's estimate
    rho_s, m : ndarray of shape (V,), the Torrance-Sparrow lobe per lumitexel
    fitted : ndarray of shape (V,) bool
    eta : float
    out : ndarray of shape (V, C), written: the refined albedo, or ``albedo`` where not refined
    """
    V = offsets.shape[0] - 1
    C = fr.shape[1]
    for v in prange(V):
        for c in range(C):
            out[v, c] = albedo[v, c]
        ok = fitted[v]
        a_min = np.inf
        for c in range(C):
            ok = ok and math.isfinite(albedo[v, c])
            a_min = min(a_min, albedo[v, c])
        if not ok:
            continue
        s, e = offsets[v], offsets[v + 1]
        est = np.empty((C, e - s))
        voters = 0
        m2 = m[v] * m[v]
        for j in range(s, e):
            good = True
            for c in range(C):
                good = good and math.isfinite(fr[j, c])
            if not good:
                continue
            if not (cos_i[j] > 0.0 and cos_o[j] > 0.0):
                continue
            p, t = ts_p[j], ts_t[j]
            spec = rho_s[v] * p * math.exp(-t / m2) / m2 if p != 0.0 else 0.0      # Eq. 12
            ft = ft_prod[j]
            if not spec < MAX_SPECULAR_SHARE * a_min / math.pi * ft:
                continue
            for c in range(C):
                est[c, voters] = math.pi * (fr[j, c] - spec) / ft                   # Eqs. 9-10
            voters += 1
        if voters >= MIN_VOTERS:
            for c in range(C):
                out[v, c] = median_inplace(est[c], voters)            # = np.median, no copy


def refine_albedo_ragged(offsets, n, wi, wo, fr, albedo, rho_s, m, fitted, eta: float = ETA_SKIN,
                         geometry: SampleGeometry | None = None) -> np.ndarray:
    """:func:`refine_albedo` on ragged lumitexels (``offsets`` (V + 1,), per-sample ``n``/``wi``/``wo`` (S, 3),
    ``fr`` (S, C)); ``geometry``: their :func:`~skin_model.sample_geometry.sample_geometry` at ``eta``, if the
    pass has it (``n``, ``wi``, ``wo`` are then not read)."""
    fr = np.ascontiguousarray(fr, np.float64)
    geo = geometry if geometry is not None else sample_geometry(n, wi, wo, eta)
    if geo.eta != float(eta) or len(geo) != len(fr):
        raise ValueError(f"the geometry is of {len(geo)} samples at eta {geo.eta}, not {len(fr)} at {eta}")
    out = np.empty(np.shape(albedo))
    refine_kernel(np.ascontiguousarray(offsets, np.int64), geo.cos_i, geo.cos_o, geo.ft, geo.ts_p, geo.ts_t, fr,
                  np.ascontiguousarray(albedo, np.float64), np.ascontiguousarray(rho_s, np.float64),
                  np.ascontiguousarray(m, np.float64), np.ascontiguousarray(fitted, np.bool_), out)
    return out


def refine_albedo(n, wi, wo, fr, albedo, rho_s, m, fitted, eta: float = ETA_SKIN) -> np.ndarray:
    """Albedo (V, C) re-estimated with the fitted Torrance-Sparrow lobe subtracted.

    Parameters
    ----------
    n : ndarray of shape (V, 3)
    wi, wo : ndarray of shape (V, K, 3)
    fr : ndarray of shape (V, K, C), NaN for missing samples
    albedo : ndarray of shape (V, C), Eq. 9's estimate
    rho_s, m : ndarray of shape (V,), the lobe per lumitexel
    fitted : ndarray of bool, shape (V,), lumitexels whose lobe fit succeeded
    """
    offsets, n_s, wi_s, wo_s, fr_s = dense_to_ragged(n, wi, wo, fr)
    return refine_albedo_ragged(offsets, n_s, wi_s, wo_s, fr_s, albedo, rho_s, m, fitted, eta)
