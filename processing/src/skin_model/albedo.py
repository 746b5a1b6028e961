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

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

import numpy as np

from .brdf.fresnel import ETA_SKIN, fresnel_transmittance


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
