"""Subsurface scattering of skin: diffusion profiles, fits, albedo inversion.

Radii in mm, coefficients in mm^-1, profiles R(r) in mm^-2 per unit power
entering the skin, float64 throughout.

* :mod:`.fresnel` -- Fdr, A and Fresnel moments of the skin-air boundary;
* :mod:`.dipole` -- Jensen 2001 dipole R_d(r), sigma_tr (Weyrich 2006,
  Eq. 15) and the total diffuse reflectance (Eq. 16);
* :mod:`.albedo` -- inversion of Eq. 16 and sigma_a, sigma_s' from the
  average albedo and sigma_tr_avg (Sec. 5.4);
* :mod:`.beam_diffusion` -- photon beam diffusion (Habel 2013) with the
  boundary of d'Eon 2012, the better profile model;
* :mod:`.pbd_correction` -- PBD times a Monte Carlo table of its error at
  skin's g = 0.9 and eta = 1.38, the model that holds at low absorption;
* :mod:`.fit` -- fits of either model to a fiber profile.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006.
.. [2] H. W. Jensen et al., "A Practical Model for Subsurface Light
   Transport", SIGGRAPH 2001.
.. [3] R. Habel, P. H. Christensen, W. Jarosz, "Photon Beam Diffusion",
   EGSR 2013.
"""

from skin_model.subsurface.albedo import apparent_albedo, scattering_from_albedo
from skin_model.subsurface.beam_diffusion import beam_diffusion_rd
from skin_model.subsurface.dipole import ETA_SKIN, dipole_rd, jensen_diffuse_reflectance, sigma_tr
from skin_model.subsurface.pbd_correction import corrected_pbd_rd
from skin_model.subsurface.fit import STATUS_MESSAGES, ProfileFit, fit_dipole, fit_profile
from skin_model.subsurface.fresnel import (
    diffuse_fresnel_reflectance,
    fresnel_dielectric,
    fresnel_moment,
    internal_reflection_A)

SIGMA_TR_AVG = (0.5508, 0.9791, 1.5497)
"""Population-average sigma_tr, mm^-1, r/g/b (Weyrich 2006, Sec. 5.4)."""

__all__ = [
    "ETA_SKIN",
    "SIGMA_TR_AVG",
    "STATUS_MESSAGES",
    "ProfileFit",
    "apparent_albedo",
    "beam_diffusion_rd",
    "corrected_pbd_rd",
    "diffuse_fresnel_reflectance",
    "dipole_rd",
    "fit_dipole",
    "fit_profile",
    "fresnel_dielectric",
    "fresnel_moment",
    "internal_reflection_A",
    "jensen_diffuse_reflectance",
    "scattering_from_albedo",
    "sigma_tr",
]
