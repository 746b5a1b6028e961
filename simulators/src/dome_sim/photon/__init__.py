"""Monte Carlo photon transport: the ground truth for subsurface models.

A normally incident pencil beam on a semi-infinite homogeneous medium
(absorption, scattering, Henyey-Greenstein phase function, Fresnel
boundary of relative index eta), traced by a numba kernel in parallel.

References
----------
.. [1] L. Wang, S. L. Jacques, L. Zheng, "MCML - Monte Carlo modeling of
   light transport in multi-layered tissues", Comput. Methods Programs
   Biomed. 47 (1995) 131-146.
"""

from dome_sim.photon.transport import PhotonProfile, default_cache_dir, simulate_pencil_beam

__all__ = ["PhotonProfile", "default_cache_dir", "simulate_pencil_beam"]
