"""The glTF 2.0 and OpenUSD + MaterialX exports, read back by their own libraries, and the GGX lobe fit."""

import json

import numpy as np
import pytest

gl = pytest.importorskip("pygltflib")
pxr = pytest.importorskip("pxr")
mx = pytest.importorskip("MaterialX")

from skin_model.bench.render import synthetic_head  # noqa: E402
from skin_model.brdf.fresnel import fresnel_reflectance  # noqa: E402
from skin_model.export.gltf import write_gltf  # noqa: E402
from skin_model.export.lobe_fit import fit_ggx_to_ts, ggx_lobe  # noqa: E402
from skin_model.export.usd_materialx import write_usd_materialx  # noqa: E402


@pytest.fixture(scope="module")
def model():
    return synthetic_head(40, 64)


def test_ggx_lobe_against_closed_forms():
    # at normal incidence and reflection: D = 1/(pi alpha^2), G = 1, so the lobe is F0 / (pi alpha^2)
    alpha, z = 0.3, np.array([[0.0, 0.0, 1.0]])
    assert ggx_lobe(z, z, alpha)[0] == pytest.approx(fresnel_reflectance(1.0) / (np.pi * alpha ** 2), rel=1e-12)
    # D_GGX is normalised: int D cos(theta_h) d omega_h = 1 (midpoint rule in theta_h)
    th = (np.arange(20000) + 0.5) * (np.pi / 2) / 20000
    c = np.cos(th)
    d = alpha ** 2 / (np.pi * c ** 4 * (alpha ** 2 + np.tan(th) ** 2) ** 2)
    assert np.sum(d * c * np.sin(th)) * 2 * np.pi * (np.pi / 2) / 20000 == pytest.approx(1.0, abs=1e-4)


def test_ggx_fit_of_the_torrance_sparrow_lobe_reports_its_loss():
    fit = fit_ggx_to_ts(0.3)
    # GGX and Beckmann of the same alpha share the peak and differ in the tails: the fitted alpha
    # stays within 20 % of m, and the residual is neither zero (different shapes) nor the whole lobe
    assert abs(fit.alpha / 0.3 - 1) < 0.2
    assert 0.02 < fit.residual < 0.3


def test_gltf_reads_back_with_its_structure(model, tmp_path):
    summary = write_gltf(model, tmp_path / "g")
    doc = gl.GLTF2().load(str(tmp_path / "g" / "face.glb"))
    assert doc.asset.version == "2.0"
    blob = doc.binary_blob()
    assert len(blob) >= doc.buffers[0].byteLength
    for view in doc.bufferViews:
        assert view.byteOffset % 4 == 0 and view.byteOffset + view.byteLength <= doc.buffers[0].byteLength
    prim = doc.meshes[0].primitives[0]

    def read(index, dtype, width):
        acc = doc.accessors[index]
        view = doc.bufferViews[acc.bufferView]
        return np.frombuffer(blob, dtype, acc.count * width, view.byteOffset).reshape(acc.count, width)

    pos = read(prim.attributes.POSITION, np.float32, 3)
    assert np.allclose(pos, model.mesh.vertices_mm / 1000.0, atol=1e-6)      # metres, glTF's unit
    acc = doc.accessors[prim.attributes.POSITION]
    assert np.allclose(acc.min, pos.min(axis=0)) and np.allclose(acc.max, pos.max(axis=0))   # required by spec
    idx = read(prim.indices, np.uint32, 1).reshape(-1, 3)
    assert np.array_equal(idx, model.mesh.faces) and idx.max() < len(pos)
    tangents = read(prim.attributes.TANGENT, np.float32, 4)
    normals = read(prim.attributes.NORMAL, np.float32, 3)
    assert np.allclose(np.linalg.norm(tangents[:, :3], axis=1), 1, atol=1e-5)
    assert np.all(np.abs(tangents[:, 3]) == 1) and np.abs(np.sum(tangents[:, :3] * normals, 1)).max() < 1e-5
    assert set(doc.extensionsUsed) == set(doc.materials[0].extensions)
    assert doc.materials[0].extensions["KHR_materials_ior"]["ior"] == pytest.approx(model.subsurface.eta)
    # the lobe's weight 4 s rho_s rides on the specular colour: factor x sRGB-decoded texture
    import cv2
    from skin_model.export.lobe_fit import ggx_of_m
    spec = doc.materials[0].extensions["KHR_materials_specular"]
    tex = cv2.imread(str(tmp_path / "g" / doc.images[spec["specularColorTexture"]["index"]].uri))[..., 1] / 255.0
    linear = np.where(tex <= 0.04045, tex / 12.92, ((tex + 0.055) / 1.055) ** 2.4)     # IEC 61966-2-1
    want = 4 * ggx_of_m(model.brdf["m"])[1] * model.brdf["rho_s"]
    assert np.allclose(linear * spec["specularColorFactor"][0], want, rtol=0.02, atol=2e-3)  # 8-bit steps
    for image in doc.images:
        assert (tmp_path / "g" / image.uri).is_file()
    assert json.loads((tmp_path / "g" / "export.json").read_text())["images"] == summary["images"]


def test_usd_stage_opens_and_materialx_validates(model, tmp_path):
    from pxr import Usd, UsdGeom, UsdShade
    write_usd_materialx(model, tmp_path / "u")
    stage = Usd.Stage.Open(str(tmp_path / "u" / "face.usda"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Face/face"))
    assert len(mesh.GetPointsAttr().Get()) == len(model.mesh.vertices_mm)
    assert len(mesh.GetFaceVertexIndicesAttr().Get()) == 3 * len(model.mesh.faces)
    st = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").Get())
    assert np.allclose(st[:, 1], 1 - model.mesh.uv[:, 1], atol=1e-6)          # USD's t runs up
    material, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
    shader = UsdShade.Shader(stage.GetPrimAtPath(material.GetPath().AppendChild("face_openpbr")))
    assert shader.GetIdAttr().Get() == "ND_open_pbr_surface_surfaceshader"
    assert shader.GetInput("base_color").HasConnectedSource()
    assert shader.GetInput("geometry_normal").HasConnectedSource()
    # the mean free path per channel, 1 / (sigma_a + sigma_s'), from the package's coefficients
    sub = model.subsurface
    mfp = shader.GetInput("subsurface_radius").Get() * np.array(shader.GetInput("subsurface_radius_scale").Get())
    assert np.allclose(mfp, 1 / (np.asarray(sub.sigma_a) + np.asarray(sub.sigma_s_prime)), rtol=1e-6)
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(tmp_path / "u" / "face.mtlx"))
    lib = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), lib)
    doc.importLibrary(lib)
    ok, why = doc.validate()
    assert ok, why
    node = doc.getNode("face_openpbr")
    assert node.getNodeDef().getName() == "ND_open_pbr_surface_surfaceshader"
    assert node.getInputValue("specular_ior") == pytest.approx(sub.eta)
    for image in doc.getNodeGraph("NG_face").getNodes("image"):
        assert (tmp_path / "u" / image.getInputValue("file")).is_file()
