"""The face model as OpenUSD with a MaterialX OpenPBR Surface material.

Written with the formats' own libraries (``pxr`` from ``usd-core``,
``MaterialX``): ``face.usda`` (the mesh in millimetres, ``metersPerUnit``
0.001, ``st`` with t up as USD and MaterialX read textures, normals), its
material as a UsdShade network of MaterialX nodes (``ND_open_pbr_surface_surfaceshader``,
``ND_image_*``, ``ND_normalmap_float``: the ids Hydra's MaterialX support
reads), the same network as a standalone ``face.mtlx``, and the maps as
linear EXR textures.  The mapping (docs/rendering.md, "Exports"):

* ``base_color`` = albedo ``alpha``; ``base_metalness`` 0.
* ``specular_ior`` = 1.38 (the model's ``Fr``); ``specular_roughness`` =
  ``sqrt(alpha_GGX(m))`` and ``specular_weight`` = ``4 s(m) rho_s`` from
  :mod:`.lobe_fit` (OpenPBR's lobe is GGX; the fit's residual is what is lost).
* ``subsurface_weight`` 1, ``subsurface_color`` = ``alpha`` (OpenPBR's
  "observed reflection colour", which the dipole's coefficients were
  inverted from, Eq. 16), ``subsurface_radius`` x ``subsurface_radius_scale``
  = the mean free path ``1 / (sigma_a + sigma_s')`` per channel in mm.
  OpenPBR leaves the profile to the renderer (random walk or a diffusion
  profile), so the radial falloff is the renderer's, not the dipole's.
* ``geometry_normal`` = the normal map in the tangent frame of the mesh's
  per-vertex tangents (:mod:`.tangent_space`, ``"vertex"``); the micro-normal
  map has no slot in OpenPBR and is left out.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.export.lobe_fit import ggx_of_m
from skin_model.export.tangent_space import tangent_space_map
from skin_model.geometry.mesh import Mesh
from skin_model.maps.exr import write_exr

__all__ = ["openpbr_parameters", "write_usd_materialx"]

MATERIAL = "FaceSkin"


def openpbr_parameters(model) -> tuple[dict, dict]:
    """Texture images (float32 arrays, by file stem) and constant OpenPBR inputs of ``model``."""
    alpha, scale = ggx_of_m(np.nan_to_num(model.brdf["m"], nan=0.3))
    sub = model.subsurface
    mfp_mm = 1.0 / (np.asarray(sub.sigma_a, float) + np.asarray(sub.sigma_s_prime, float))
    images = {
        "albedo": np.nan_to_num(model.albedo).astype(np.float32),
        "specular_weight": (4.0 * scale * np.nan_to_num(model.brdf["rho_s"])).astype(np.float32),
        "specular_roughness": np.sqrt(alpha).astype(np.float32),
        "normal_tangent": (0.5 + 0.5 * tangent_space_map(model.normal, model.mesh, "vertex")).astype(np.float32),
    }
    constants = {"base_weight": 1.0, "base_metalness": 0.0, "specular_ior": float(sub.eta),
                 "subsurface_weight": 1.0, "subsurface_radius": float(mfp_mm.max()),
                 "subsurface_radius_scale": (mfp_mm / mfp_mm.max()).tolist()}
    return images, constants


# (node, MaterialX node def, output type, image file stem, OpenPBR input it feeds)
_TEXTURES = (("albedo_tex", "ND_image_color3", "color3", "albedo", ("base_color", "subsurface_color")),
             ("specular_weight_tex", "ND_image_float", "float", "specular_weight", ("specular_weight",)),
             ("specular_roughness_tex", "ND_image_float", "float", "specular_roughness", ("specular_roughness",)),
             ("normal_tex", "ND_image_vector3", "vector3", "normal_tangent", ()))


def _write_images(folder: Path, images: dict) -> None:
    for stem, img in images.items():
        channels = {"Y": img} if img.ndim == 2 else dict(zip("RGB", np.moveaxis(img, -1, 0)))
        write_exr(folder / f"{stem}.exr", channels)


def _mtlx_document(constants: dict):
    import MaterialX as mx
    doc = mx.createDocument()
    graph = doc.addNodeGraph("NG_face")
    for name, _, kind, stem, _ in _TEXTURES:
        node = graph.addNode("image", name, kind)
        node.setInputValue("file", f"{stem}.exr", "filename")
        if kind == "color3":
            node.getInput("file").setColorSpace("lin_rec709")
        graph.addOutput(f"{name}_out", kind).setConnectedNode(node)
    nmap = graph.addNode("normalmap", "normal_map", "vector3")
    nmap.addInput("in", "vector3").setConnectedNode(graph.getNode("normal_tex"))
    graph.addOutput("normal_out", "vector3").setConnectedNode(nmap)
    shader = doc.addNode("open_pbr_surface", "face_openpbr", "surfaceshader")
    for name, _, kind, _, targets in _TEXTURES:
        for target in targets:
            shader.addInput(target, kind).setConnectedOutput(graph.getOutput(f"{name}_out"))
    shader.addInput("geometry_normal", "vector3").setConnectedOutput(graph.getOutput("normal_out"))
    for key, value in constants.items():
        shader.setInputValue(key, mx.Color3(*value) if isinstance(value, list) else float(value),
                             "color3" if isinstance(value, list) else "float")
    material = doc.addMaterialNode(MATERIAL, shader)
    return doc, material


def _usd_material(stage, constants: dict):
    from pxr import Sdf, UsdShade
    material = UsdShade.Material.Define(stage, f"/Face/Materials/{MATERIAL}")
    shader = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("face_openpbr"))
    shader.CreateIdAttr("ND_open_pbr_surface_surfaceshader")
    kinds = {"float": Sdf.ValueTypeNames.Float, "color3": Sdf.ValueTypeNames.Color3f,
             "vector3": Sdf.ValueTypeNames.Float3}
    for key, value in constants.items():
        kind = "color3" if isinstance(value, list) else "float"
        shader.CreateInput(key, kinds[kind]).Set(tuple(value) if isinstance(value, list) else float(value))
    for name, nodedef, kind, stem, targets in _TEXTURES:
        tex = UsdShade.Shader.Define(stage, material.GetPath().AppendChild(name))
        tex.CreateIdAttr(nodedef)
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(f"./{stem}.exr"))
        out = tex.CreateOutput("out", kinds[kind])
        for target in targets:
            shader.CreateInput(target, kinds[kind]).ConnectToSource(out)
        if not targets:
            nmap = UsdShade.Shader.Define(stage, material.GetPath().AppendChild("normal_map"))
            nmap.CreateIdAttr("ND_normalmap_float")
            nmap.CreateInput("in", kinds["vector3"]).ConnectToSource(out)
            shader.CreateInput("geometry_normal", kinds["vector3"]).ConnectToSource(
                nmap.CreateOutput("out", kinds["vector3"]))
    material.CreateSurfaceOutput("mtlx").ConnectToSource(shader.CreateOutput("out", Sdf.ValueTypeNames.Token))
    return material


def _usd_mesh(stage, mesh):
    from pxr import UsdGeom, Vt
    prim = UsdGeom.Mesh.Define(stage, "/Face/face")
    v, f = mesh.vertices_mm, mesh.faces
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v.astype(np.float32)))
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(f), 3, np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(f.astype(np.int32).ravel()))
    prim.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(Mesh(v, f).vertex_normals().astype(np.float32)))
    prim.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    prim.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    st = mesh.uv.astype(np.float32).copy()
    st[:, 1] = 1.0 - st[:, 1]                      # the package's v runs down the image; USD's t up
    from pxr import Sdf
    api = UsdGeom.PrimvarsAPI(prim)
    api.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(st))
    lo, hi = v.min(axis=0), v.max(axis=0)
    prim.CreateExtentAttr([tuple(map(float, lo)), tuple(map(float, hi))])
    return prim


def write_usd_materialx(model, out) -> dict:
    """Write ``out/face.usda``, ``out/face.mtlx`` and their EXR textures; return what was written."""
    from pxr import Usd, UsdGeom, UsdShade
    out = Path(out)
    out.mkdir(parents=True, exist_ok=False)
    images, constants = openpbr_parameters(model)
    _write_images(out, images)
    doc, _ = _mtlx_document(constants)
    import MaterialX as mx
    mx.writeToXmlFile(doc, str(out / "face.mtlx"))
    stage = Usd.Stage.CreateNew(str(out / "face.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, 0.001)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Face").GetPrim())
    prim = _usd_mesh(stage, model.mesh)
    material = _usd_material(stage, constants)
    UsdShade.MaterialBindingAPI.Apply(prim.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    summary = {"format": "openusd+materialx", "files": ["face.usda", "face.mtlx"], "units": "mm",
               "shader": "open_pbr_surface", "textures": [f"{s}.exr" for s in images], "constants": constants,
               "left_out": ["micro-normal map", "the dipole's radial profile (OpenPBR's is the renderer's)"]}
    (out / "export.json").write_text(json.dumps(summary, indent=1))
    return summary
