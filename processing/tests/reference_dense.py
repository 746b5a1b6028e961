"""Dense NumPy statements of Eq. 9 and the albedo refinement: the reference the ragged kernels are tested against.

These were the product's implementations before the ragged layout (issue 12);
they stay here, in the tests, as plain array formulas over every slot of a
dense (V, K) lumitexel, filled or not.
"""

from __future__ import annotations

import numpy as np

from skin_model.brdf.fresnel import ETA_SKIN, fresnel_transmittance
from skin_model.brdf.torrance_sparrow import torrance_sparrow

MAX_SPECULAR_SHARE = 0.2
MIN_VOTERS = 5


def diffuse_albedo_dense(n, wi, wo, fr, eta: float = ETA_SKIN, k_discard: int = 5,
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
    n = np.asarray(n, dtype=np.float64)
    wi = np.asarray(wi, dtype=np.float64)
    wo = np.asarray(wo, dtype=np.float64)
    fr = np.asarray(fr, dtype=np.float64)
    if fr.ndim not in (2, 3) or wi.shape[:2] != fr.shape[:2] or wo.shape != wi.shape:
        raise ValueError(f"need wi, wo of shape (V, K, 3) and fr of shape (V, K[, C]); "
                         f"got {wi.shape}, {wo.shape}, {fr.shape}")
    grey = fr.ndim == 2
    if grey:
        fr = fr[..., None]
    cos_i = np.einsum("vkc,vc->vk", wi, n)
    cos_o = np.einsum("vkc,vc->vk", wo, n)
    cos_min = np.minimum(cos_i, cos_o)
    ok_geom = cos_min >= max(np.cos(np.radians(max_angle_deg)), 1e-6)
    ft = fresnel_transmittance(cos_i, eta) * fresnel_transmittance(cos_o, eta)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.pi * fr / ft[..., None]  # Weyrich 2006, Eq. 9
        penalty = 1.0 + grazing_penalty * (1.0 / cos_min - 1.0)
    usable = ok_geom[..., None] & np.isfinite(fr)
    score = np.where(usable, ratio * penalty[..., None], np.inf)
    k = int(k_discard)
    if k >= fr.shape[1]:
        alpha = np.full((fr.shape[0], fr.shape[2]), np.nan)
    else:
        pick = np.argpartition(score, k, axis=1)[:, k : k + 1, :]
        alpha = np.take_along_axis(ratio, pick, axis=1)[:, 0, :]
        alpha = np.where(usable.sum(axis=1) > k, alpha, np.nan)
    return alpha[:, 0] if grey else alpha


def refine_albedo_dense(n, wi, wo, fr, albedo, rho_s, m, fitted, eta: float = ETA_SKIN) -> np.ndarray:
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
