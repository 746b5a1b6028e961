"""The face model as a Mitsuba 3 scene: textured diffuse plus the Beckmann lobe, the dome's cameras and LEDs.

The surface (Weyrich 2006, Eqs. 10 and 12-13, as ``dome render --no-subsurface``
draws it) is a ``blendbsdf`` of weight 1/2 between two Mitsuba plugins, each
under its own ``normalmap`` (the package's normal map for the diffuse term,
its micro-normal map for the lobe, both in Mitsuba's tangent frame,
:mod:`.tangent_space`); the weight halves each term, so each texture carries
a factor 2:

* diffuse, Eq. 10 ``alpha/pi Ft(omega_i) Ft(omega_o)``: ``plastic`` with no
  specular layer and ``nonlinear=false`` evaluates
  ``d / (1 - F_dr) / eta^2 Ft_i Ft_o / pi`` (``F_dr`` = Mitsuba's internal
  diffuse Fresnel reflectance at ``1/eta``), so its ``diffuse_reflectance`` is
  ``d = 2 eta^2 (1 - F_dr) alpha``;
* lobe, Eq. 12 ``rho_s (1/pi) D G Fr / (cos_i cos_o)``: the printed ``D/pi``
  is Mitsuba's normalised Beckmann distribution with ``alpha = m``, and a
  ``roughconductor`` with ``eta = 1.38, k = 0`` has exactly the dielectric
  Fresnel ``Fr`` of the skin model (the conductor formula at ``k = 0``), so
  ``D G F / (4 cos_i cos_o)`` with ``specular_reflectance = 2 * 4 rho_s``
  is Eq. 12 up to ``G``: Mitsuba's Smith masking-shadowing for Beckmann
  against the paper's V-cavity ``G`` (equal to 1 % away from grazing; see
  docs/rendering.md for the measured difference).

What the scene leaves out, and why:

* the subsurface transport (Eq. 6's dipole integral, modulated by ``M``):
  Mitsuba 3 has no dipole BSSRDF, and the volume the dipole stands for (a
  homogeneous ``sigma_a``, ``sigma_s'`` half-space behind a dielectric
  boundary) needs a closed mesh, while the package's face is an open sheet,
  and a homogeneous medium cannot carry the albedo's variation ``M(x)``.  The
  coefficients are in ``export.json``; the diffuse term is Eq. 10's local
  form, equal to the subsurface term under light that varies slowly over a
  diffuse mean free path;
* the LED beam: a Mitsuba ``point`` emitter is isotropic, so each LED's
  intensity is its calibrated ``I(w)`` toward the face's centre;
  ``export.json`` records how much ``I(w)`` varies over the face.

Every dome camera is a ``perspective`` sensor (id = the camera's name) and
every LED a scene of its own, ``scene_led<K>.xml``, because Mitsuba's direct
integrator samples emitters at random and a dark LED would waste samples.
Units are millimetres, as the package's mesh; a render times the camera's
``gain`` (``export.json``) is in the units of ``dome render``.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Eqs. 10, 12, 13.
.. [Mitsuba 3] W. Jakob et al., Mitsuba 3 renderer, plugins plastic, roughconductor,
   blendbsdf, normalmap, perspective, point (mitsuba-renderer.org).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.geometry.mesh import Mesh
from skin_model.export.tangent_space import tangent_space_map

__all__ = ["MITSUBA_VARIANT", "use_mitsuba", "mitsuba_surface_maps", "write_mitsuba_scene",
           "sensor_dict", "emitter_of_led"]

MITSUBA_VARIANT = "scalar_rgb"   # the llvm_ad variants need an LLVM the wheels do not bring


def use_mitsuba():
    """The ``mitsuba`` module with a CPU variant set (``scalar_rgb`` unless one is set already)."""
    import mitsuba as mi
    if mi.variant() is None:
        mi.set_variant(MITSUBA_VARIANT)
    return mi


def _filled(a: np.ndarray, value: float) -> np.ndarray:
    return np.where(np.isfinite(a), a, value).astype(np.float32)


def mitsuba_surface_maps(model, micro_normal: np.ndarray | None = None) -> dict:
    """The textures of the Mitsuba surface (see the module docstring), float32 arrays by file stem.

    ``micro_normal`` (H, W, 3), object space, is the lobe's normal map (default the
    package's blended micro-normal map); NaN texels take the normal map's normal.
    """
    mi = use_mitsuba()
    eta = float(model.subsurface.eta)
    f_dr = float(mi.fresnel_diffuse_reflectance(1.0 / eta))   # Mitsuba's F_dr of the plastic's inner side
    rho_s = _filled(model.brdf["rho_s"], 0.0)
    micro = model.micro_normal if micro_normal is None else micro_normal
    micro = np.where(np.all(np.isfinite(micro), axis=-1, keepdims=True), micro, model.normal)
    return {
        # blendbsdf weight 1/2 (factor 2); plastic divides by eta^2 (1 - F_dr)
        "diffuse_reflectance": 2.0 * eta * eta * (1.0 - f_dr) * _filled(model.albedo, 0.0),
        # blendbsdf weight 1/2 (factor 2); Eq. 12 lacks Cook-Torrance's 1/4 (factor 4)
        "specular_reflectance": np.repeat(8.0 * rho_s[..., None], 3, axis=-1),
        "alpha": _filled(model.brdf["m"], 0.3)[..., None],            # Eq. 13's m is Beckmann's alpha
        "normal_tangent": 0.5 + 0.5 * tangent_space_map(model.normal, model.mesh, "triangle"),
        "micro_normal_tangent": 0.5 + 0.5 * tangent_space_map(micro, model.mesh, "triangle"),
    }


def _bitmap(name: str) -> dict:
    return {"type": "bitmap", "filename": f"{name}.exr", "raw": True, "filter_type": "bilinear",
            "wrap_mode": "clamp"}


def _surface_bsdf(eta: float) -> dict:
    diffuse = {"type": "plastic", "diffuse_reflectance": _bitmap("diffuse_reflectance"),
               "specular_reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]},
               "int_ior": eta, "ext_ior": 1.0, "nonlinear": False}
    lobe = {"type": "roughconductor", "distribution": "beckmann", "alpha": _bitmap("alpha"),
            "eta": {"type": "rgb", "value": [eta] * 3}, "k": {"type": "rgb", "value": [0.0] * 3},
            "specular_reflectance": _bitmap("specular_reflectance")}
    return {"type": "blendbsdf", "weight": 0.5,
            "diffuse": {"type": "normalmap", "normalmap": _bitmap("normal_tangent"), "bsdf": diffuse},
            "lobe": {"type": "normalmap", "normalmap": _bitmap("micro_normal_tangent"), "bsdf": lobe}}


def _write_mesh(mesh, path: Path) -> None:
    mi = use_mitsuba()
    v, f = mesh.vertices_mm, mesh.faces
    shape = mi.Mesh("face", len(v), len(f), has_vertex_normals=True, has_vertex_texcoords=True)
    params = mi.traverse(shape)
    params["vertex_positions"] = v.astype(np.float32).ravel()
    params["faces"] = f.astype(np.uint32).ravel()
    params["vertex_normals"] = Mesh(v, f).vertex_normals().astype(np.float32).ravel()
    params["vertex_texcoords"] = mesh.uv.astype(np.float32).ravel()
    params.update()
    shape.write_ply(str(path))


def sensor_dict(camera, width: int | None = None) -> dict:
    """A Mitsuba ``perspective`` sensor of a calibrated :class:`PinholeCamera`.

    Mitsuba's camera looks along its local +z with +y up and +x to the image's left;
    its pixel centres are at half-integers where the calibration's are at integers,
    so the principal point moves by half a pixel.  Mitsuba's pixels are square: the field
    of view is the one of ``fx``, and a calibration whose ``fy`` differs by more than
    0.1 % (0.1 px at 100 px from the centre), or with skew, is refused.
    """
    mi = use_mitsuba()
    K = camera.K
    if abs(K[0, 0] - K[1, 1]) > 1e-3 * K[0, 0] or abs(K[0, 1]) > 1e-6 * K[0, 0]:
        raise ValueError(f"camera {camera.name}: Mitsuba's perspective sensor needs square pixels and no skew "
                         f"(fx {K[0, 0]:.3f}, fy {K[1, 1]:.3f}, skew {K[0, 1]:.3g})")
    W, H = camera.width, camera.height
    R = np.asarray(camera.R, float)
    to_world = np.eye(4)
    to_world[:3, 0], to_world[:3, 1], to_world[:3, 2] = -R[0], -R[1], R[2]     # left, up, forward
    to_world[:3, 3] = camera.center_mm
    scale = 1.0 if width is None else int(width) / W
    return {"type": "perspective", "fov_axis": "x",
            "fov": float(np.degrees(2.0 * np.arctan(W / (2.0 * K[0, 0])))),
            # Mitsuba puts the principal point at film (1/2 - offset) in units of the film, the
            # same at any resolution (the sign checked by test_export_mitsuba's sensor test)
            "principal_point_offset_x": float((W / 2.0 - K[0, 2] - 0.5) / W),
            "principal_point_offset_y": float((H / 2.0 - K[1, 2] - 0.5) / H),
            "near_clip": 10.0, "far_clip": 1.0e5,
            "to_world": mi.ScalarTransform4f(to_world.tolist()),
            "film": {"type": "hdrfilm", "width": max(1, int(round(W * scale))),
                     "height": max(1, int(round(H * scale))), "pixel_format": "rgb",
                     "rfilter": {"type": "box"}}}


def emitter_of_led(lights, led: int, face_points_mm: np.ndarray) -> tuple[dict, dict]:
    """A ``point`` emitter for LED ``led`` and what its beam does over the face.

    Returns the emitter (intensity ``I(w)`` toward the face's centre) and
    ``{"beam_at_centre", "beam_spread"}``: the beam factor used and the largest
    relative departure of ``I(w)`` from it over ``face_points_mm`` (N, 3).
    """
    pos = np.asarray(lights.positions_mm[led], float)
    i0 = np.asarray(lights.intensity[led], float)
    centre = 0.5 * (face_points_mm.min(axis=0) + face_points_mm.max(axis=0))
    beam = lights.beam.get(led) if lights.beam else None
    out = face_points_mm - pos
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    c = (centre - pos) / np.linalg.norm(centre - pos)
    b_c = np.ones(len(i0)) if beam is None else np.asarray(beam(c[None]))[0]
    b_all = np.ones((len(out), len(i0))) if beam is None else np.asarray(beam(out))
    spread = float(np.max(np.abs(b_all / b_c - 1.0)))
    emitter = {"type": "point", "position": pos.tolist(),
               "intensity": {"type": "rgb", "value": (i0 * b_c).tolist()}}
    return emitter, {"beam_at_centre": b_c.tolist(), "beam_spread": spread}


def write_mitsuba_scene(model, out, cameras: dict, lights, micro_normal=None) -> dict:
    """Write ``out``: ``face.ply``, the textures (EXR), ``scene_led<K>.xml`` per LED and ``export.json``.

    Parameters
    ----------
    model : FaceModel with a mesh
    out : folder (created; must not exist)
    cameras : dict of str -> PinholeCamera (cameras.json)
    lights : LightCalibration (lights.json)
    micro_normal : (H, W, 3), optional, the lobe's micro-normal map (default the package's)

    Returns
    -------
    dict: what was written (also ``export.json``).
    """
    mi = use_mitsuba()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=False)
    _write_mesh(model.mesh, out / "face.ply")
    for name, img in mitsuba_surface_maps(model, micro_normal).items():
        mi.Bitmap(np.ascontiguousarray(img, np.float32)).write(str(out / f"{name}.exr"))
    eta = float(model.subsurface.eta)
    base = {"type": "scene", "integrator": {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0},
            "face": {"type": "ply", "filename": "face.ply", "face_normals": False, "bsdf": _surface_bsdf(eta)}}
    for name, cam in cameras.items():
        base[name] = sensor_dict(cam)
    config = mi.parser.ParserConfig(mi.variant())
    beams = {}
    for led in sorted(lights.positions_mm):
        emitter, beams[int(led)] = emitter_of_led(lights, led, model.mesh.vertices_mm)
        state = mi.parser.parse_dict(config, {**base, f"led{int(led)}": emitter})
        mi.parser.write_file(state, str(out / f"scene_led{int(led)}.xml"))
    sub = model.subsurface
    doc = {"format": "mitsuba3", "variant": MITSUBA_VARIANT, "units": "mm",
           "scenes": {str(k): f"scene_led{k}.xml" for k in beams},
           "sensors": list(cameras), "camera_gain": {k: float(v) for k, v in lights.camera_gain.items()},
           "leds": {str(k): v for k, v in beams.items()},
           "subsurface_omitted": {"sigma_a_per_mm": np.asarray(sub.sigma_a).tolist(),
                                  "sigma_s_prime_per_mm": np.asarray(sub.sigma_s_prime).tolist(),
                                  "eta": eta, "why": "Mitsuba 3 has no dipole BSSRDF; the face is an open "
                                  "sheet, not the closed boundary a homogeneous medium needs"}}
    (out / "export.json").write_text(json.dumps(doc, indent=1))
    return doc
