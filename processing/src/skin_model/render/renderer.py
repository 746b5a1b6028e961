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


@dataclass
class _Pixels:
    """What each covered pixel sees (N pixels): the surface point, its maps, and the view."""

    p: np.ndarray                  # (N, 3) mm
    uv: np.ndarray                 # (N, 2)
    n: np.ndarray                  # (N, 3) the normal map's normal
    nm: np.ndarray                 # (N, 3) the view's micro-normal (the smooth normal where none)
    albedo: np.ndarray             # (N, 3)
    wo: np.ndarray                 # (N, 3)
    cos_o: np.ndarray              # (N,)
    ft_o: np.ndarray               # (N,) Ft(omega_o)
    lobe: str
    rho_s: np.ndarray | float
    shape: np.ndarray | float


@dataclass
class _Texels:
    """The texture-space surface the subsurface integral runs over, and the irradiance it gathers."""

    surface: object
    p: np.ndarray                  # (T, 3) mm, covered texels
    n: np.ndarray                  # (T, 3)
    e: np.ndarray                  # (T, 3) E_t, summed over the lights


def _pixels(model, scene: RenderScene, cov: PixelCoverage, centre: np.ndarray, eta: float, stats: dict) -> _Pixels:
    """Per covered pixel: point, uv, normal and micro-normal, albedo, view direction and the lobe's values."""
    mesh, cam = model.mesh, scene.camera
    lobe, lobe_params = lobe_parameters(model, scene.brdf)
    p = cov.interpolate(mesh.faces, mesh.vertices_mm)
    uv = np.clip(cov.interpolate(mesh.faces, mesh.uv.astype(np.float64)), 0.0, 1.0)
    n = _unit(sample_map(model.normal, uv).astype(np.float64))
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
    return _Pixels(p, uv, n, nm, albedo, wo, cos_o, ft_o, lobe, rho_s, shape)


def _texels(model, scene: RenderScene) -> _Texels:
    size = int(scene.subsurface_texture_px or model.shape[1])
    surface = texel_surface(model.mesh, size)
    tex_p = surface.position_mm[surface.covered]
    tex_n = _unit(sample_map(model.normal, surface.uv()[surface.covered]).astype(np.float64))
    return _Texels(surface, tex_p, tex_n, np.zeros((len(tex_p), 3)))


def _lights(model, scene: RenderScene, px: _Pixels, tex: _Texels | None, centre: np.ndarray, eta: float,
            stats: dict) -> tuple[np.ndarray, np.ndarray]:
    """Every light's specular and (without subsurface) local diffuse term at the pixels; with subsurface,
    the irradiance E_t gathered into ``tex.e``.  Returns (specular, local diffuse), (N, 3) each."""
    mesh = model.mesh
    cast_shadows = scene.shadows == "on" or (scene.shadows == "auto" and not mesh.is_planar())
    stats["shadow_maps"] = 0
    spec = np.zeros((len(px.p), 3))
    local = np.zeros((len(px.p), 3))
    for light in scene.lights:
        wi, e_perp = light.towards(px.p)
        cos_i = _dot(px.n, wi)
        vis = np.ones(len(px.p))
        smap = None
        if cast_shadows:
            smap = shadow_map(mesh.vertices_mm, mesh.faces, light.shadow_eye(centre), scene.shadow_map_px)
            stats["shadow_maps"] += 1
            vis = smap.visibility(px.p, cos_i)
        e_pix = e_perp * vis[:, None]
        cos_im = _dot(px.nm, wi)
        fs = specular_brdf(px.lobe, px.nm, wi, px.wo, px.rho_s, px.shape, eta)
        spec += (fs * np.clip(cos_im, 0.0, None))[:, None] * e_pix          # Eq. 6, first line
        if tex is None:
            ft_i = fresnel_transmittance(np.clip(cos_i, 0.0, 1.0), eta)
            local += px.albedo / np.pi * (ft_i * px.ft_o * np.clip(cos_i, 0.0, None))[:, None] * e_pix  # Eq. 10
        else:
            twi, te = light.towards(tex.p)
            tcos = _dot(tex.n, twi)
            tvis = smap.visibility(tex.p, tcos) if smap is not None else 1.0
            ft_t = fresnel_transmittance(np.clip(tcos, 0.0, 1.0), eta)
            tex.e += te * (ft_t * np.clip(tcos, 0.0, None) * tvis)[:, None]  # E_t = Ft_i E
    return spec, local


def _subsurface(model, scene: RenderScene, px: _Pixels, tex: _Texels, stats: dict) -> np.ndarray:
    """The subsurface term at the pixels (Eq. 6, second line), from the texels the pixels read."""
    surface = tex.surface
    S = surface.size
    e_grid = np.zeros((S, S, 3))
    e_grid[surface.covered] = tex.e
    texels = _visible_texels(px.uv, S, surface.covered)
    profile = radial_profile(model.subsurface)
    integral = integrate_dipole(surface, e_grid, profile, texels, int(scene.subsurface_samples))
    l_grid = np.zeros((S, S, 3))
    l_grid[texels[:, 0], texels[:, 1]] = integral
    done = np.zeros((S, S))
    done[texels[:, 0], texels[:, 1]] = 1.0
    # the integral at the pixel: bilinear over the texels that have it (never mixing in a gutter's 0)
    at_pixel = sample_map(l_grid, px.uv) / np.maximum(sample_map(done, px.uv), 1e-9)[:, None]
    modulation = sample_map(model.modulation, px.uv).astype(np.float64)
    stats.update(subsurface_texels=int(len(texels)), subsurface_samples=int(scene.subsurface_samples),
                 subsurface_texture_px=S, dipole_r_max_mm=profile.r_max_mm.tolist())
    # Weyrich 2006, Eq. 6, second line, with M of Eq. 7 and the 1/pi of Eq. 5
    return px.ft_o[:, None] / np.pi * modulation * at_pixel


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
    mesh = model.mesh
    eta = float(model.subsurface.eta)
    cov: PixelCoverage = rasterize_view(scene.camera, mesh.vertices_mm, mesh.faces)
    centre = 0.5 * (mesh.vertices_mm.min(axis=0) + mesh.vertices_mm.max(axis=0))
    px = _pixels(model, scene, cov, centre, eta, stats)
    seconds["raster_s"] = time.perf_counter() - t0
    tex = None
    if scene.subsurface:
        t = time.perf_counter()
        tex = _texels(model, scene)
        seconds["texels_s"] = time.perf_counter() - t
    t = time.perf_counter()
    spec, diffuse = _lights(model, scene, px, tex, centre, eta, stats)
    seconds["lights_s"] = time.perf_counter() - t
    stats["subsurface_texels"] = 0
    if tex is not None:
        t = time.perf_counter()
        diffuse = _subsurface(model, scene, px, tex, stats)
        seconds["subsurface_s"] = time.perf_counter() - t
    front = px.cos_o > 0.0
    diffuse = np.where(front[:, None], diffuse, 0.0) * scene.gain
    spec = spec * scene.gain
    total = diffuse + spec
    seconds["total_s"] = time.perf_counter() - t0
    covered = np.zeros(cov.shape[0] * cov.shape[1], bool)
    covered[cov.pixels] = True
    f32 = lambda a, fill=0.0: cov.image(a, fill).astype(np.float32)  # noqa: E731
    return Render(f32(total), covered.reshape(cov.shape), f32(px.uv, np.nan), f32(diffuse), f32(spec), stats, seconds)
