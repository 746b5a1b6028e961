"""The face model as glTF 2.0 for real-time viewers: metallic-roughness PBR from Torrance-Sparrow.

Written with ``pygltflib``: ``face.glb`` (mesh in metres, normals,
tangents, uv; the textures as PNG files beside it).  The material, and what
each part of the mapping gives up:

* ``baseColorTexture`` = the albedo (sRGB-encoded 8 bit), ``metallicFactor`` 0.
  glTF's dielectric weights its diffuse by one Fresnel transmittance,
  ``1 - F(V.H)``, where Eq. 10 has ``Ft(omega_i) Ft(omega_o)``; the
  subsurface term (the dipole) has no glTF counterpart and is left out.
* the lobe: glTF has only GGX, so each texel's Beckmann ``m`` becomes the
  GGX ``alpha`` and scale ``s`` of :mod:`.lobe_fit` (residual 7 to 29 %
  of the lobe over the dome's angles for m from 0.05 to 1); roughness
  ``sqrt(alpha)`` in the green channel of ``metallicRoughnessTexture``.
* ``KHR_materials_ior`` = 1.38 (skin, as the model's ``Fr``) and the lobe's
  weight ``4 s rho_s`` (Eq. 12 has no Cook-Torrance 1/4) as
  ``KHR_materials_specular``'s specular colour, which scales ``F0``:
  ``specularColorFactor`` = the largest weight, ``specularColorTexture``
  (sRGB) = weight / that.  Skin's weights exceed glTF's ``specularFactor``
  range [0, 1] (the demo's face: 2 on average), so the colour carries them;
  it scales the Schlick ``F0`` only, not the rise toward grazing.
* ``normalTexture`` = the package's normal map in the tangent frame of the
  exported per-vertex ``TANGENT`` (:mod:`.tangent_space`, ``"vertex"``); the
  micro-normal map (the lobe's own normals) has no slot and is left out.

References
----------
.. [glTF 2.0] Khronos Group, glTF 2.0 Specification; KHR_materials_ior, KHR_materials_specular.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pygltflib as gl

from skin_model.edit.preview import srgb8
from skin_model.export.lobe_fit import ggx_of_m
from skin_model.export.tangent_space import tangent_space_map, vertex_tangents
from skin_model.geometry.mesh import Mesh

__all__ = ["write_gltf"]

_MM_TO_M = 1e-3


def _write_png(path: Path, rgb_or_rgba: np.ndarray) -> None:
    img = np.ascontiguousarray(rgb_or_rgba)
    order = [2, 1, 0, 3][: img.shape[-1]]          # OpenCV writes BGR(A)
    if not cv2.imwrite(str(path), img[..., order]):
        raise OSError(f"could not write {path}")


def _unit8(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(np.nan_to_num(x), 0.0, 1.0) * 255).astype(np.uint8)


def gltf_textures(model) -> tuple[dict, dict]:
    """The PNG images (uint8 arrays by file name) and what the mapping clipped."""
    alpha, scale = ggx_of_m(np.nan_to_num(model.brdf["m"], nan=0.3))
    weight = 4.0 * scale * np.nan_to_num(model.brdf["rho_s"])
    zeros = np.zeros(alpha.shape)
    tangent = tangent_space_map(model.normal, model.mesh, "vertex")
    top = max(float(weight.max()), 1e-6)
    images = {
        "base_color.png": srgb8(model.albedo, 1.0),
        "metallic_roughness.png": _unit8(np.stack([zeros, np.sqrt(alpha), zeros], -1)),
        "normal.png": _unit8(0.5 + 0.5 * tangent),
        "specular_color.png": srgb8(np.repeat(weight[..., None], 3, axis=-1), top),
    }
    return images, {"specular_color_factor": top, "specular_weight_median": float(np.median(weight)),
                    "albedo_clipped_fraction": float(np.mean(np.any(model.albedo > 1.0, axis=-1)))}


def _accessor(blob: bytearray, views: list, accessors: list, data: np.ndarray, kind: str, target: int) -> int:
    comp = gl.UNSIGNED_INT if data.dtype == np.uint32 else gl.FLOAT
    raw = np.ascontiguousarray(data).tobytes()
    views.append(gl.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(raw), target=target))
    blob.extend(raw)
    blob.extend(b"\0" * (-len(blob) % 4))           # glTF: accessors 4-byte aligned
    flat = data.reshape(len(data), -1)
    accessors.append(gl.Accessor(bufferView=len(views) - 1, componentType=comp, count=len(data), type=kind,
                                 min=flat.min(axis=0).tolist() if kind != gl.SCALAR else None,
                                 max=flat.max(axis=0).tolist() if kind != gl.SCALAR else None))
    return len(accessors) - 1


def _material(eta: float, specular_color: float) -> gl.Material:
    tex = lambda i: gl.TextureInfo(index=i)  # noqa: E731
    return gl.Material(
        name="facedome_skin", doubleSided=False,
        pbrMetallicRoughness=gl.PbrMetallicRoughness(baseColorTexture=tex(0), metallicFactor=0.0,
                                                     roughnessFactor=1.0, metallicRoughnessTexture=tex(1)),
        normalTexture=gl.NormalMaterialTexture(index=2),
        extensions={"KHR_materials_ior": {"ior": eta},
                    "KHR_materials_specular": {"specularFactor": 1.0, "specularColorFactor": [specular_color] * 3,
                                               "specularColorTexture": {"index": 3}}})


def write_gltf(model, out) -> dict:
    """Write ``out/face.glb`` and its PNG textures; return what was written (also ``out/export.json``)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=False)
    images, clipped = gltf_textures(model)
    for name, img in images.items():
        _write_png(out / name, img)
    mesh = model.mesh
    v, f = mesh.vertices_mm, mesh.faces
    normals = Mesh(v, f).vertex_normals()
    blob, views, accessors = bytearray(), [], []
    attrs = gl.Attributes(
        POSITION=_accessor(blob, views, accessors, (v * _MM_TO_M).astype(np.float32), gl.VEC3, gl.ARRAY_BUFFER),
        NORMAL=_accessor(blob, views, accessors, normals.astype(np.float32), gl.VEC3, gl.ARRAY_BUFFER),
        TANGENT=_accessor(blob, views, accessors, vertex_tangents(v, f, mesh.uv, normals).astype(np.float32),
                          gl.VEC4, gl.ARRAY_BUFFER),
        TEXCOORD_0=_accessor(blob, views, accessors, mesh.uv.astype(np.float32), gl.VEC2, gl.ARRAY_BUFFER))
    indices = _accessor(blob, views, accessors, f.astype(np.uint32).ravel(), gl.SCALAR, gl.ELEMENT_ARRAY_BUFFER)
    doc = gl.GLTF2(
        asset=gl.Asset(version="2.0", generator="facedome skin_model.export.gltf"),
        scene=0, scenes=[gl.Scene(nodes=[0])], nodes=[gl.Node(mesh=0, name="face")],
        meshes=[gl.Mesh(name="face", primitives=[gl.Primitive(attributes=attrs, indices=indices, material=0)])],
        materials=[_material(float(model.subsurface.eta), clipped["specular_color_factor"])],
        samplers=[gl.Sampler(magFilter=gl.LINEAR, minFilter=gl.LINEAR_MIPMAP_LINEAR,
                             wrapS=gl.CLAMP_TO_EDGE, wrapT=gl.CLAMP_TO_EDGE)],
        images=[gl.Image(uri=name) for name in images],
        textures=[gl.Texture(sampler=0, source=i) for i in range(len(images))],
        bufferViews=views, accessors=accessors, buffers=[gl.Buffer(byteLength=len(blob))],
        extensionsUsed=["KHR_materials_ior", "KHR_materials_specular"])
    doc.set_binary_blob(bytes(blob))
    doc.save_binary(str(out / "face.glb"))
    summary = {"format": "gltf2", "file": "face.glb", "units": "m", "images": list(images), **clipped,
               "left_out": ["subsurface (dipole)", "micro-normal map", "Eq. 10's second Fresnel factor"]}
    (out / "export.json").write_text(json.dumps(summary, indent=1))
    return summary
