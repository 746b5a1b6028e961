"""Analytic specular lobes and Fresnel terms of the skin model (Weyrich 2006, Sec. 5.3)."""

from .blinn_phong import blinn_phong
from .fresnel import (
    ETA_SKIN,
    fresnel_reflectance,
    fresnel_reflectance_polarised,
    fresnel_transmittance)
from .torrance_sparrow import beckmann_d, torrance_sparrow

__all__ = [
    "ETA_SKIN",
    "beckmann_d",
    "blinn_phong",
    "fresnel_reflectance",
    "fresnel_reflectance_polarised",
    "fresnel_transmittance",
    "torrance_sparrow",
]
