"""Skin reflectance model (Weyrich et al. 2006): NumPy arrays in, arrays out."""

# Reflectance: Fresnel, specular lobes, HDR merge, albedo, BRDF fit (Weyrich 2006, Secs. 5-5.3).
from .albedo import diffuse_albedo
from .brdf import blinn_phong, fresnel_reflectance, fresnel_transmittance, torrance_sparrow
from .fit import BrdfFit, FitStatus, fit_brdf, fit_brdf_uniform
from .hdr import merge_hdr

# Subsurface: dipole and beam-diffusion profiles, fits, Eq. 16 inversion (Weyrich 2006, Sec. 5.4).
from skin_model.subsurface import (
    SIGMA_TR_AVG,
    ProfileFit,
    apparent_albedo,
    beam_diffusion_rd,
    diffuse_fresnel_reflectance,
    dipole_rd,
    fit_dipole,
    fit_profile,
    internal_reflection_A,
    jensen_diffuse_reflectance,
    scattering_from_albedo,
    sigma_tr,
)

# Geometry, normals, texture maps and model choice (Weyrich 2006, Secs. 4-5.3).
from .geometry.atlas import build_atlas
from .geometry.clean import CleanReport, clean_mesh
from .geometry.ply import read_mesh, read_ply, write_ply
from .geometry.subdivide import loop_step, subdivide_to
from .maps import bake_vertex_values, push_pull, rasterize_atlas, read_exr, write_exr
from .normals import (correct_normals, micro_normals, photometric_normals, refine_positions,
                      vertex_adjacency)
