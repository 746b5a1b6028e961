"""Rendering a face model package through a dome camera: Weyrich 2006, Eq. 6, pass by pass.

Per covered pixel (:mod:`.raster`) the surface point, its uv and the maps'
values there; per light (:mod:`.lights`) its direction, the intensity
reaching the point and, when the scene can cast one, the shadow
(:mod:`.shadows`).  The radiance is the sum of

* the surface reflection ``fs(omega_o, omega_i) E_micro`` of the chosen lobe on the
  view's micro-normal (:mod:`.specular`; Eq. 6, first line), with
  ``E_micro = I(w) (N_micro . omega_i) / d^2``;
* the diffuse reflection, either the subsurface integral of :mod:`.dipole_integral`
  modulated by ``M`` (Eq. 6, second line; Eq. 7), or, when the scene turns
  subsurface off, the local ``alpha/pi Ft(omega_i) Ft(omega_o) E`` (Eq. 10),
  both on the normal map's normal (subsurface transport averages the
  micro-geometry out).

The result is radiance in the reference camera's units times the camera's
radiometric gain: the units of that camera's HDR-merged frames.  Only the
passes a scene asks for run; :attr:`Render.stats` counts what each did.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 5-8, 10-13.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from skin_model.brdf.fresnel import fresnel_transmittance
from skin_model.render.dipole_integral import integrate_dipole, radial_profile
from skin_model.render.raster import PixelCoverage, rasterize_view
from skin_model.render.scene import RenderScene
from skin_model.render.shadows import shadow_map
from skin_model.render.specular import lobe_parameters, specular_brdf, view_micro_normals
from skin_model.render.texture_space import sample_map, texel_surface

__all__ = ["Render", "render_face"]


@dataclass
class Render:
    """A rendered image and what it took.

    Attributes
    ----------
    image : ndarray of float32, shape (H, W, 3), linear, the camera's HDR units; 0 off the face
    covered : ndarray of bool, shape (H, W), pixels that see the face
    uv : ndarray of float32, shape (H, W, 2), texture coordinates seen (NaN off the face)
    diffuse, specular : ndarray of float32, shape (H, W, 3), the two terms of ``image``
    stats : dict, work per pass (shadow maps, texels integrated, ...)
    seconds : dict, wall time per pass
    """

    image: np.ndarray
    covered: np.ndarray
    uv: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray
    stats: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)


def _unit(a: np.ndarray) -> np.ndarray:
    return a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-300)


def _dot(a, b):
    return np.einsum("nc,nc->n", a, b)


def _visible_texels(uv: np.ndarray, size: int, covered: np.ndarray) -> np.ndarray:
    """(row, col) of the covered texels a bilinear look-up at ``uv`` (N, 2) reads."""
    x = np.clip(uv[:, 0] * size - 0.5, 0, size - 1)
    y = np.clip(uv[:, 1] * size - 0.5, 0, size - 1)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    mark = np.zeros((size, size), bool)
    for dy in (0, 1):
        for dx in (0, 1):
            mark[np.minimum(y0 + dy, size - 1), np.minimum(x0 + dx, size - 1)] = True
    return np.argwhere(mark & covered)


def render_face(model, scene: RenderScene) -> Render:
    """Render ``model`` (a FaceModel with a mesh) as ``scene`` asks.

    Raises
    ------
    ValueError
        The package has no mesh, or lacks the BRDF maps the scene's ``brdf`` needs.
    """
    if model.mesh is None:
        raise ValueError("this face model package has no mesh.npz (written before face-model/2): "
                         "process the session again to render it")
    t0 = time.perf_counter()
    seconds, stats = {}, {"lights": len(scene.lights)}
    mesh, cam = model.mesh, scene.camera
    lobe, lobe_params = lobe_parameters(model, scene.brdf)
    eta = float(model.subsurface.eta)

    cov: PixelCoverage = rasterize_view(cam, mesh.vertices_mm, mesh.faces)
    p = cov.interpolate(mesh.faces, mesh.vertices_mm)
    uv = np.clip(cov.interpolate(mesh.faces, mesh.uv.astype(np.float64)), 0.0, 1.0)
    n = _unit(sample_map(model.normal, uv).astype(np.float64))
    centre = 0.5 * (mesh.vertices_mm.min(axis=0) + mesh.vertices_mm.max(axis=0))
    view_dir = _unit((cam.center_mm - centre)[None])[0]
    micro_map, micro_weights = view_micro_normals(model, view_dir, scene.camera_dirs)
    nm = sample_map(micro_map, uv).astype(np.float64)
    no_micro = ~np.all(np.isfinite(nm), axis=1)        # processing found no highlight there: the smooth normal
    nm = _unit(np.where(no_micro[:, None], n, nm))
    albedo = sample_map(model.albedo, uv).astype(np.float64)
    wo = _unit(cam.center_mm - p)
    cos_o = _dot(n, wo)
    ft_o = fresnel_transmittance(np.clip(cos_o, 0.0, 1.0), eta)
    rho_s = lobe_params["rho_s"]
    shape = lobe_params["m" if lobe == "ts" else "exponent"]
    rho_s = sample_map(rho_s, uv) if np.ndim(rho_s) else rho_s
    shape = sample_map(shape, uv) if np.ndim(shape) else shape
    stats.update(pixels=int(len(cov.pixels)), micro_normal_views=micro_weights,
                 pixels_without_micro_normal=int(no_micro.sum()))
    seconds["raster_s"] = time.perf_counter() - t0

    cast_shadows = scene.shadows == "on" or (scene.shadows == "auto" and not mesh.is_planar())
    stats["shadow_maps"] = 0
    surface = None
    if scene.subsurface:
        t = time.perf_counter()
        size = int(scene.subsurface_texture_px or model.shape[1])
        surface = texel_surface(mesh, size)
        tex_p = surface.position_mm[surface.covered]
        tex_uv = surface.uv()[surface.covered]
        tex_n = _unit(sample_map(model.normal, tex_uv).astype(np.float64))
        tex_e = np.zeros((len(tex_p), 3))
        seconds["texels_s"] = time.perf_counter() - t

    spec = np.zeros((len(p), 3))
    local = np.zeros((len(p), 3))
    t_light = time.perf_counter()
    for light in scene.lights:
        wi, e_perp = light.towards(p)
        cos_i = _dot(n, wi)
        vis = np.ones(len(p))
        smap = None
        if cast_shadows:
            smap = shadow_map(mesh.vertices_mm, mesh.faces, light.shadow_eye(centre), scene.shadow_map_px)
            stats["shadow_maps"] += 1
            vis = smap.visibility(p, cos_i)
        e_pix = e_perp * vis[:, None]
        cos_im = _dot(nm, wi)
        fs = specular_brdf(lobe, nm, wi, wo, rho_s, shape, eta)
        spec += (fs * np.clip(cos_im, 0.0, None))[:, None] * e_pix          # Eq. 6, first line
        if not scene.subsurface:
            ft_i = fresnel_transmittance(np.clip(cos_i, 0.0, 1.0), eta)
            local += albedo / np.pi * (ft_i * ft_o * np.clip(cos_i, 0.0, None))[:, None] * e_pix  # Eq. 10
        else:
            twi, te = light.towards(tex_p)
            tcos = _dot(tex_n, twi)
            tvis = smap.visibility(tex_p, tcos) if smap is not None else 1.0
            ft_t = fresnel_transmittance(np.clip(tcos, 0.0, 1.0), eta)
            tex_e += te * (ft_t * np.clip(tcos, 0.0, None) * tvis)[:, None]  # E_t = Ft_i E
    seconds["lights_s"] = time.perf_counter() - t_light

    diffuse = local
    if scene.subsurface:
        t = time.perf_counter()
        S = surface.size
        e_grid = np.zeros((S, S, 3))
        e_grid[surface.covered] = tex_e
        texels = _visible_texels(uv, S, surface.covered)
        profile = radial_profile(model.subsurface)
        integral = integrate_dipole(surface, e_grid, profile, texels, int(scene.subsurface_samples))
        l_grid = np.zeros((S, S, 3))
        l_grid[texels[:, 0], texels[:, 1]] = integral
        done = np.zeros((S, S))
        done[texels[:, 0], texels[:, 1]] = 1.0
        # the integral at the pixel: bilinear over the texels that have it (never mixing in a gutter's 0)
        at_pixel = sample_map(l_grid, uv) / np.maximum(sample_map(done, uv), 1e-9)[:, None]
        modulation = sample_map(model.modulation, uv).astype(np.float64)
        # Weyrich 2006, Eq. 6, second line, with M of Eq. 7 and the 1/pi of Eq. 5
        diffuse = ft_o[:, None] / np.pi * modulation * at_pixel
        stats.update(subsurface_texels=int(len(texels)), subsurface_samples=int(scene.subsurface_samples),
                     subsurface_texture_px=S, dipole_r_max_mm=profile.r_max_mm.tolist())
        seconds["subsurface_s"] = time.perf_counter() - t
    else:
        stats["subsurface_texels"] = 0
    front = cos_o > 0.0
    diffuse = np.where(front[:, None], diffuse, 0.0) * scene.gain
    spec = spec * scene.gain
    total = diffuse + spec
    seconds["total_s"] = time.perf_counter() - t0
    covered = np.zeros(cov.shape[0] * cov.shape[1], bool)
    covered[cov.pixels] = True
    f32 = lambda a, fill=0.0: cov.image(a, fill).astype(np.float32)  # noqa: E731
    return Render(f32(total), covered.reshape(cov.shape), f32(uv, np.nan), f32(diffuse), f32(spec), stats, seconds)
