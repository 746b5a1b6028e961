"""What every kernel of a lobe pass computes from a sample's directions alone, computed once.

Eq. 9's albedo, Eq. 10's residual, the albedo refinement and the
Torrance-Sparrow fit of Eq. 14 all start from the same per-sample geometry:
the cosines ``cos_i = n . w_i`` and ``cos_o = n . w_o`` with the sample's
normal, the transmittance product ``Ft(w_i) Ft(w_o)`` (Eqs. 9-10) and the
lobe's geometric factors ``P`` and ``t`` of Eq. 12 (``fs_TS = rho_s P
exp(-t / m^2) / m^2``).  A pass fits the lobe twice and refines the albedo in
between, so computing these once a pass instead of in every kernel removes
most of their arithmetic (two square roots and a Fresnel term each, twice
for ``Ft``).  Each kernel reads them with exactly the arithmetic it used to
do itself, so the results are unchanged to the last bit.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 9, 10, 12, 14.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from skin_model.brdf.fresnel import transmittance
from skin_model.brdf.geometry import local_cosines
from skin_model.brdf.torrance_sparrow import ts_factors


@dataclass(frozen=True)
class SampleGeometry:
    """Per-sample geometry of ``S`` ragged samples (arrays of shape (S,) float64).

    Attributes
    ----------
    cos_i, cos_o : the normal's cosines with ``w_i`` and ``w_o``
    ft : ``Ft(cos_i) Ft(cos_o)``, each clipped to [0, 1] (:func:`skin_model.albedo.transmittance`)
    ts_p, ts_t : Eq. 12's ``P`` and ``t`` (both 0 where a direction is at or below the surface)
    eta : the relative index of refraction they were computed with
    """

    cos_i: np.ndarray
    cos_o: np.ndarray
    ft: np.ndarray
    ts_p: np.ndarray
    ts_t: np.ndarray
    eta: float

    def __len__(self) -> int:
        return len(self.cos_i)


@njit(parallel=True, cache=True, nogil=True)
def geometry_kernel(n, wi, wo, eta, cos_i, cos_o, ft, ts_p, ts_t):
    """:class:`SampleGeometry`'s arrays of every sample, written (``n``, ``wi``, ``wo`` of shape (S, 3))."""
    for k in prange(n.shape[0]):
        ci, co, cd, ch = local_cosines(n[k, 0], n[k, 1], n[k, 2], wi[k, 0], wi[k, 1], wi[k, 2],
                                       wo[k, 0], wo[k, 1], wo[k, 2])
        cos_i[k], cos_o[k] = ci, co
        ft[k] = transmittance(ci, eta) * transmittance(co, eta)
        ts_p[k], ts_t[k] = ts_factors(ci, co, cd, ch, eta)


def sample_geometry(n, wi, wo, eta: float) -> SampleGeometry:
    """The :class:`SampleGeometry` of samples with normals ``n`` and directions ``wi``, ``wo`` (S, 3)."""
    n = np.ascontiguousarray(n, np.float64)
    S = len(n)
    out = [np.empty(S) for _ in range(5)]
    geometry_kernel(n, np.ascontiguousarray(wi, np.float64), np.ascontiguousarray(wo, np.float64), float(eta),
                    *out)
    return SampleGeometry(*out, float(eta))
