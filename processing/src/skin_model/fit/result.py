"""Result of the specular BRDF fits (their status vocabulary: :mod:`skin_model.fit.status`).

A fit never raises for one bad lumitexel: it returns per-lumitexel arrays and
an integer status that says why a fit was declined or should be distrusted
(the paper interpolates "lumitexels with a badly conditioned fit" when it
builds the BRDF texture, Weyrich 2006, Sec. 5.3).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from skin_model.fit.status import FitStatus


@dataclass(frozen=True)
class BrdfFit:
    """Per-lumitexel result of :func:`fit_brdf` (or one value for the uniform fit).

    Attributes
    ----------
    model : str
        ``"torrance_sparrow"`` or ``"blinn_phong"``.
    rho_s : ndarray of shape (V,) or (), float64
        Scaling coefficient of Eq. 11 or Eq. 12.
    shape_param : ndarray of shape (V,) or (), float64
        ``m`` (Torrance-Sparrow) or ``exponent`` (Blinn-Phong); also exposed
        under that name.
    rms : ndarray of shape (V,) or (), float64
        Eq. 14 error at the optimum (same units as ``fs * cos(theta_i)``).
    status : ndarray of shape (V,) or (), int8
        :class:`FitStatus` codes.
    n_samples : ndarray of shape (V,) or (), int32
        Samples with non-zero Eq. 14 weight.

    Dict-like access works too: ``fit["rho_s"]``, ``fit["m"]``, ``fit.keys()``.
    """

    model: str
    rho_s: np.ndarray
    shape_param: np.ndarray
    rms: np.ndarray
    status: np.ndarray
    n_samples: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def shape_name(self) -> str:
        """``"m"`` or ``"exponent"``."""
        return "m" if self.model == "torrance_sparrow" else "exponent"

    @property
    def m(self) -> np.ndarray:
        """Beckmann roughness (Torrance-Sparrow fits only)."""
        if self.model != "torrance_sparrow":
            raise AttributeError("a Blinn-Phong fit has 'exponent', not 'm'")
        return self.shape_param

    @property
    def exponent(self) -> np.ndarray:
        """Specular exponent (Blinn-Phong fits only)."""
        if self.model != "blinn_phong":
            raise AttributeError("a Torrance-Sparrow fit has 'm', not 'exponent'")
        return self.shape_param

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of ``status == FITTED``."""
        return self.status == FitStatus.FITTED

    @property
    def status_names(self) -> np.ndarray:
        """Status codes as lower-case names, e.g. ``"no_highlight"``."""
        names = np.array([s.name.lower() for s in FitStatus])
        return names[self.status]

    def keys(self):
        return ("rho_s", self.shape_name, "rms", "status", "n_samples")

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def counts(self) -> dict:
        """Number of lumitexels per status name."""
        return {s.name.lower(): int(np.count_nonzero(self.status == s)) for s in FitStatus}
