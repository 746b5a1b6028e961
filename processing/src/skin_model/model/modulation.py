"""Modulation texture and homogeneous subsurface parameters of a face.

Weyrich 2006 models the diffuse reflectance as a homogeneous subsurface
term R_d(r) under a zero-thickness absorbing film M(x) (Sec. 3, Eq. 6), and
derives (Sec. 4, Eq. 7)

    R_d(r) M(x_o) = R(r) alpha(x_o) / alpha_avg,

so with R_d = R (the fitted profile) the modulation texture is
``M(x) = alpha(x) / alpha_avg`` per channel, where ``alpha_avg`` is the
average of all albedo map values. By construction the mean of M over the
texels used for alpha_avg is exactly 1.

The subsurface coefficients are spatially uniform: either from the Eq. 16
inversion of alpha_avg with sigma_tr_avg (Sec. 5.4,
:func:`skin_model.scattering_from_albedo`) or from the subject's fiber
measurements.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Eqs. 6, 7,
   15, 16 and Sec. 5.4.
.. [2] H. W. Jensen, J. Buhler, "A Rapid Hierarchical Rendering Technique
   for Translucent Materials", SIGGRAPH 2002.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skin_model.subsurface import SIGMA_TR_AVG, dipole_rd, scattering_from_albedo, sigma_tr

__all__ = ["SubsurfaceParameters", "average_albedo", "modulation_texture",
           "subsurface_from_albedo", "subsurface_from_fits", "modulated_rd"]


@dataclass(frozen=True)
class SubsurfaceParameters:
    """Homogeneous subsurface coefficients of a face, per channel.

    Attributes
    ----------
    sigma_a, sigma_s_prime, sigma_tr : ndarray of shape (C,)
        mm^-1.
    alpha_avg : ndarray of shape (C,)
        Average albedo the modulation texture is relative to.
    eta : float
    source : str
        ``"albedo"`` (Eq. 16 inversion with sigma_tr_avg) or ``"measured"``.
    """

    sigma_a: np.ndarray
    sigma_s_prime: np.ndarray
    sigma_tr: np.ndarray
    alpha_avg: np.ndarray
    eta: float = 1.38
    source: str = "albedo"

    def to_dict(self) -> dict:
        """JSON types (float64 values, exact via repr round trip)."""
        return dict(sigma_a_per_mm=[float(v) for v in self.sigma_a],
                    sigma_s_prime_per_mm=[float(v) for v in self.sigma_s_prime],
                    sigma_tr_per_mm=[float(v) for v in self.sigma_tr],
                    alpha_avg=[float(v) for v in self.alpha_avg], eta=float(self.eta),
                    source=self.source)

    @classmethod
    def from_dict(cls, d: dict) -> "SubsurfaceParameters":
        """Inverse of :meth:`to_dict`; unknown keys are errors."""
        keys = {"sigma_a_per_mm", "sigma_s_prime_per_mm", "sigma_tr_per_mm", "alpha_avg", "eta",
                "source"}
        if set(d) != keys:
            raise ValueError(f"subsurface keys {sorted(d)} != {sorted(keys)}")
        a = lambda k: np.asarray(d[k], dtype=np.float64)  # noqa: E731
        return cls(a("sigma_a_per_mm"), a("sigma_s_prime_per_mm"), a("sigma_tr_per_mm"),
                   a("alpha_avg"), float(d["eta"]), str(d["source"]))


def average_albedo(albedo: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """alpha_avg: mean of the finite albedo texels (inside ``mask``), (C,).

    Parameters
    ----------
    albedo : ndarray of shape (H, W, C)
    mask : ndarray of bool, shape (H, W), optional
        Texels belonging to the face.
    """
    a = np.asarray(albedo, dtype=np.float64)
    ok = np.isfinite(a)
    if mask is not None:
        ok &= np.asarray(mask, bool)[..., None]
    n = ok.sum(axis=(0, 1))
    if np.any(n == 0):
        raise ValueError("no finite albedo texels in some channel")
    return np.where(ok, a, 0.0).sum(axis=(0, 1)) / n


def modulation_texture(albedo: np.ndarray, mask: np.ndarray | None = None,
                       alpha_avg: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """M(x) = alpha(x) / alpha_avg (Weyrich 2006, Eq. 7).

    Parameters
    ----------
    albedo : ndarray of shape (H, W, C)
        Diffuse albedo map alpha(x).
    mask : ndarray of bool, shape (H, W), optional
        Face texels; M is NaN outside.
    alpha_avg : ndarray of shape (C,), optional
        Default :func:`average_albedo` of the same texels.

    Returns
    -------
    M : ndarray of shape (H, W, C)
    alpha_avg : ndarray of shape (C,)
    """
    a = np.asarray(albedo, dtype=np.float64)
    avg = average_albedo(a, mask) if alpha_avg is None else np.asarray(alpha_avg, np.float64)
    m = a / avg  # Weyrich 2006, Eq. 7: R_d(r) M(x) = R(r) alpha(x) / alpha_avg
    if mask is not None:
        m = np.where(np.asarray(mask, bool)[..., None], m, np.nan)
    return m, avg


def subsurface_from_albedo(alpha_avg, sigma_tr_mm=SIGMA_TR_AVG, eta: float = 1.38):
    """sigma_a, sigma_s' from alpha_avg and sigma_tr_avg (Sec. 5.4, Eq. 16 inverted)."""
    avg = np.asarray(alpha_avg, dtype=np.float64)
    st = np.broadcast_to(np.asarray(sigma_tr_mm, dtype=np.float64), avg.shape)
    sa, ssp = scattering_from_albedo(avg, st, eta)
    return SubsurfaceParameters(np.asarray(sa), np.asarray(ssp), st.copy(), avg, eta, "albedo")


def subsurface_from_fits(sigma_a, sigma_s_prime, alpha_avg, eta: float = 1.38):
    """SubsurfaceParameters from measured fits; sigma_tr by Eq. 15."""
    sa, ssp = np.asarray(sigma_a, np.float64), np.asarray(sigma_s_prime, np.float64)
    return SubsurfaceParameters(sa, ssp, np.asarray(sigma_tr(sa, ssp)),
                                np.asarray(alpha_avg, np.float64), eta, "measured")


def modulated_rd(r_mm, modulation, params: SubsurfaceParameters) -> np.ndarray:
    """R_d(r) M(x) of Eq. 6/7 for texels ``modulation`` (..., C) and radii (R,).

    Returns ndarray of shape (R, ..., C), mm^-2.
    """
    r = np.asarray(r_mm, dtype=np.float64)
    rd = dipole_rd(r[:, None], params.sigma_a, params.sigma_s_prime, params.eta)  # (R, C)
    m = np.asarray(modulation, dtype=np.float64)
    return rd.reshape((r.size,) + (1,) * (m.ndim - 1) + (-1,)) * m[None]
