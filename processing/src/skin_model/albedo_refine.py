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

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 9, 10, 12.
"""

from __future__ import annotations

import numpy as np

from skin_model.brdf.fresnel import ETA_SKIN, fresnel_transmittance
from skin_model.brdf.torrance_sparrow import torrance_sparrow

# samples whose modelled specular is below this share of the diffuse part vote on alpha
MAX_SPECULAR_SHARE = 0.2
MIN_VOTERS = 5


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
    out = np.array(albedo, dtype=np.float64, copy=True)
    idx = np.nonzero(fitted & np.all(np.isfinite(albedo), axis=1))[0]
    if idx.size == 0:
        return out
    nn = n[idx][:, None, :]
    wi_v, wo_v, fr_v = wi[idx], wo[idx], fr[idx]
    ok = np.all(np.isfinite(fr_v), axis=-1) & np.all(np.isfinite(wi_v), axis=-1)
    wi_s = np.where(ok[..., None], wi_v, nn)
    wo_s = np.where(ok[..., None], wo_v, nn)
    spec = torrance_sparrow(nn, wi_s, wo_s, rho_s[idx][:, None], m[idx][:, None], eta)   # Eq. 12
    cos_i = np.sum(nn * wi_s, axis=-1)
    cos_o = np.sum(nn * wo_s, axis=-1)
    ft = fresnel_transmittance(cos_i, eta) * fresnel_transmittance(cos_o, eta)
    diffuse_model = out[idx][:, None, :] / np.pi * ft[..., None]
    voter = ok & (cos_i > 0) & (cos_o > 0) & (spec < MAX_SPECULAR_SHARE * diffuse_model.min(axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha_k = np.pi * (fr_v - spec[..., None]) / ft[..., None]                        # Eqs. 9-10
    alpha_k = np.where(voter[..., None], alpha_k, np.nan)
    enough = voter.sum(axis=1) >= MIN_VOTERS
    with np.errstate(all="ignore"):
        med = np.nanmedian(np.where(enough[:, None, None], alpha_k, np.nan), axis=1)
    out[idx[enough]] = med[enough]
    return out
