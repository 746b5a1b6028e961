"""Specular BRDF fits of lumitexels (Weyrich 2006, Sec. 5.3)."""

from .brdf_fit import fit_brdf, fit_brdf_ragged, fit_brdf_uniform
from .result import BrdfFit, FitStatus

__all__ = ["BrdfFit", "FitStatus", "fit_brdf", "fit_brdf_ragged", "fit_brdf_uniform"]
