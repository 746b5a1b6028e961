"""The face model on disk: EXR maps plus JSON parameters and provenance.

Folder layout (``write_face_model`` refuses an existing folder; files are
written into a hidden sibling and renamed into place at the end):

=====================  =====================================================
``albedo.exr``         diffuse albedo alpha(x), channels R, G, B
``modulation.exr``     M(x) = alpha(x) / alpha_avg (Eq. 7), channels R, G, B
``normal.exr``         normal map, channels X, Y, Z (unit vectors)
``micro_normal.exr``   micro-normal map, channels X, Y, Z
``brdf.exr``           BRDF parameter maps, one channel per parameter
                       (e.g. ``rho_s.R``, ``rho_s.G``, ``rho_s.B``, ``m``)
``subsurface.json``    sigma_a, sigma_s', sigma_tr (mm^-1), alpha_avg, eta, source
``model.json``         schema, map shape, BRDF model name, the optional parts
                       below, provenance
``mesh.npz``           (optional) the mesh the maps were baked on, with one
                       uv per vertex (:mod:`skin_model.model.face_mesh`)
``micro_normal_views   (optional) the micro-normal seen from each camera
.exr``                 (Sec. 5.1), channels ``<camera>.X``, ``.Y``, ``.Z``
``brdf_<model>.exr``   (optional) the parameter maps of another BRDF model
                       fitted in the same run (e.g. ``blinn_phong``)
=====================  =====================================================

``model.json`` of schema ``facedome.face-model/2`` lists the optional parts
it has (``mesh``, ``micro_normal_views``, ``other_brdfs``, ``uniform_brdf``:
the spatially uniform fit of each model, a few numbers); the reader refuses a
package whose files and ``model.json`` disagree.  Packages of schema
``facedome.face-model/1`` (no optional parts) are read as before.

All maps are float32 (EXR has no float64), ZIP-compressed, 2-D (H, W)
per channel; reading gives back exactly what was written, NaNs included.

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 4 (the model's parameters:
   BRDF maps, albedo map, sigma_a and sigma_s') and Eq. 7.
.. [2] OpenEXR file format, https://openexr.com.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import OpenEXR

from skin_model.model.face_mesh import MESH_FILE, FaceMesh, read_face_mesh, write_face_mesh
from skin_model.model.modulation import SubsurfaceParameters, modulation_texture

__all__ = ["FaceModel", "write_face_model", "read_face_model", "SCHEMA"]

SCHEMA = "facedome.face-model/2"
_SCHEMA_V1 = "facedome.face-model/1"
_DOC_KEYS = {"schema", "shape_px", "brdf_model", "brdf_channels", "provenance", "mesh",
             "micro_normal_views", "other_brdfs", "uniform_brdf"}
_RGB, _XYZ = ("R", "G", "B"), ("X", "Y", "Z")


@dataclass(frozen=True)
class FaceModel:
    """A face's reflectance model.

    Attributes
    ----------
    albedo : ndarray of float32, shape (H, W, 3)
        Diffuse albedo alpha(x).
    normal, micro_normal : ndarray of float32, shape (H, W, 3)
        Normal and micro-normal maps (unit vectors, texture space).
    brdf : dict of str -> ndarray of float32, shape (H, W)
        BRDF parameter maps by name (e.g. ``"rho_s.R"``, ``"m"``).
    brdf_model : str
        ``"torrance_sparrow"`` or ``"blinn_phong"``.
    subsurface : SubsurfaceParameters
    provenance : dict
        JSON-serialisable: session, pipeline version, calibration, fits.
    modulation : ndarray of float32, shape (H, W, 3)
        M(x) = alpha(x) / alpha_avg; computed from ``albedo`` if not given.
    mesh : FaceMesh, optional
        The surface the maps belong to (a renderer needs it).
    micro_normal_views : dict of str -> ndarray of float32, shape (H, W, 3)
        Micro-normal map per camera name (NaN where that camera saw no texel).
    other_brdfs : dict of str -> dict of str -> ndarray of float32, shape (H, W)
        Parameter maps of further BRDF models by model name.
    uniform_brdf : dict of str -> dict of str -> float
        The spatially uniform fit per model name (e.g. ``{"torrance_sparrow": {"rho_s": .., "m": ..}}``).
    """

    albedo: np.ndarray
    normal: np.ndarray
    micro_normal: np.ndarray
    brdf: dict
    brdf_model: str
    subsurface: SubsurfaceParameters
    provenance: dict = field(default_factory=dict)
    modulation: np.ndarray | None = None
    mesh: FaceMesh | None = None
    micro_normal_views: dict = field(default_factory=dict)
    other_brdfs: dict = field(default_factory=dict)
    uniform_brdf: dict = field(default_factory=dict)

    def __post_init__(self):
        f32 = lambda a: np.ascontiguousarray(a, dtype=np.float32)  # noqa: E731
        shape = np.shape(self.albedo)
        if len(shape) != 3 or shape[2] != 3:
            raise ValueError(f"albedo must be (H, W, 3), got {shape}")
        object.__setattr__(self, "albedo", f32(self.albedo))
        for name in ("normal", "micro_normal"):
            a = f32(getattr(self, name))
            if a.shape != shape:
                raise ValueError(f"{name} must be {shape}, got {a.shape}")
            object.__setattr__(self, name, a)
        brdf = {k: f32(v) for k, v in self.brdf.items()}
        for k, v in brdf.items():
            if v.shape != shape[:2]:
                raise ValueError(f"brdf map {k!r} must be {shape[:2]}, got {v.shape}")
        object.__setattr__(self, "brdf", brdf)
        m = self.modulation
        if m is None:  # Weyrich 2006, Eq. 7
            m, _ = modulation_texture(self.albedo, alpha_avg=self.subsurface.alpha_avg)
        object.__setattr__(self, "modulation", f32(m))
        views = {str(k): f32(v) for k, v in self.micro_normal_views.items()}
        for k, v in views.items():
            if v.shape != shape:
                raise ValueError(f"micro-normal view {k!r} must be {shape}, got {v.shape}")
        object.__setattr__(self, "micro_normal_views", views)
        others = {}
        for model_name, maps in self.other_brdfs.items():
            others[str(model_name)] = {k: f32(v) for k, v in maps.items()}
            for k, v in others[model_name].items():
                if v.shape != shape[:2]:
                    raise ValueError(f"{model_name} map {k!r} must be {shape[:2]}, got {v.shape}")
        object.__setattr__(self, "other_brdfs", others)
        uniform = {str(k): {str(p): float(x) for p, x in v.items()} for k, v in self.uniform_brdf.items()}
        object.__setattr__(self, "uniform_brdf", uniform)
        if self.mesh is not None and not isinstance(self.mesh, FaceMesh):
            raise ValueError(f"mesh must be a FaceMesh, got {type(self.mesh).__name__}")

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the maps."""
        return self.albedo.shape[:2]


def _write_exr(path: Path, channels: dict, name: str) -> None:
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage,
              "facedome_map": name}
    # OpenEXR mutates the dicts it is given: hand it copies.
    OpenEXR.File(dict(header), {k: np.ascontiguousarray(v, np.float32).copy()
                                for k, v in channels.items()}).write(str(path))


def _read_exr(path: Path) -> dict:
    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {k: np.array(v.pixels, dtype=np.float32) for k, v in f.channels().items()}


def _stack(ch: dict, names, path) -> np.ndarray:
    if set(ch) != set(names):
        raise ValueError(f"{path}: channels {sorted(ch)}, expected {list(names)}")
    return np.stack([ch[n] for n in names], -1)


def write_face_model(folder, model: FaceModel) -> Path:
    """Write ``model`` into a new folder; returns its path.

    Raises
    ------
    FileExistsError
        ``folder`` exists.
    """
    folder = Path(folder)
    if folder.exists():
        raise FileExistsError(f"{folder} exists: a face model is never overwritten")
    tmp = folder.with_name(f".{folder.name}.partial-{os.getpid()}")
    tmp.mkdir(parents=True)
    try:
        for name, arr, names in (("albedo", model.albedo, _RGB),
                                 ("modulation", model.modulation, _RGB),
                                 ("normal", model.normal, _XYZ),
                                 ("micro_normal", model.micro_normal, _XYZ)):
            _write_exr(tmp / f"{name}.exr", {n: arr[..., i] for i, n in enumerate(names)}, name)
        if model.brdf:
            _write_exr(tmp / "brdf.exr", model.brdf, "brdf")
        if model.mesh is not None:
            write_face_mesh(tmp, model.mesh)
        if model.micro_normal_views:
            _write_exr(tmp / "micro_normal_views.exr",
                       {f"{cam}.{a}": v[..., i] for cam, v in model.micro_normal_views.items()
                        for i, a in enumerate(_XYZ)}, "micro_normal_views")
        for name, maps in model.other_brdfs.items():
            _write_exr(tmp / f"brdf_{name}.exr", maps, f"brdf_{name}")
        with open(tmp / "subsurface.json", "w", encoding="utf-8") as f:
            json.dump(model.subsurface.to_dict(), f, indent=1)
        doc = {"schema": SCHEMA, "shape_px": list(model.shape), "brdf_model": model.brdf_model,
               "brdf_channels": sorted(model.brdf), "provenance": model.provenance,
               "mesh": MESH_FILE if model.mesh is not None else None,
               "micro_normal_views": sorted(model.micro_normal_views),
               "other_brdfs": {k: sorted(v) for k, v in sorted(model.other_brdfs.items())},
               "uniform_brdf": model.uniform_brdf}
        with open(tmp / "model.json", "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
        os.rename(tmp, folder)  # fails if someone created it meanwhile
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def _optional_parts(folder: Path, doc: dict) -> dict:
    """Mesh, per-view micro-normals, other BRDFs and uniform fits, as ``model.json`` declares them."""
    mesh_file = doc["mesh"]
    if mesh_file not in (None, MESH_FILE):
        raise ValueError(f"{folder}/model.json: mesh {mesh_file!r}, expected {MESH_FILE!r} or null")
    if mesh_file is None and (folder / MESH_FILE).exists():
        raise ValueError(f"{folder}: {MESH_FILE} exists but model.json declares no mesh")
    mesh = read_face_mesh(folder) if mesh_file else None
    views = {}
    if doc["micro_normal_views"]:
        ch = _read_exr(folder / "micro_normal_views.exr")
        expected = {f"{cam}.{a}" for cam in doc["micro_normal_views"] for a in _XYZ}
        if set(ch) != expected:
            raise ValueError(f"{folder}/micro_normal_views.exr: channels {sorted(ch)}, expected {sorted(expected)}")
        views = {cam: np.stack([ch[f"{cam}.{a}"] for a in _XYZ], -1) for cam in doc["micro_normal_views"]}
    others = {}
    for name, channels in doc["other_brdfs"].items():
        ch = _read_exr(folder / f"brdf_{name}.exr")
        if sorted(ch) != list(channels):
            raise ValueError(f"{folder}/brdf_{name}.exr: channels {sorted(ch)} != {list(channels)}")
        others[name] = ch
    return {"mesh": mesh, "micro_normal_views": views, "other_brdfs": others,
            "uniform_brdf": doc["uniform_brdf"]}


def read_face_model(folder) -> FaceModel:
    """Read a folder written by :func:`write_face_model` (exact float32 round trip)."""
    folder = Path(folder)
    with open(folder / "model.json", encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("schema") == _SCHEMA_V1:
        doc = {**doc, "mesh": None, "micro_normal_views": [], "other_brdfs": {}, "uniform_brdf": {}}
    elif doc.get("schema") != SCHEMA:
        raise ValueError(f"{folder}: schema {doc.get('schema')!r}, expected {SCHEMA!r} (or {_SCHEMA_V1!r})")
    if set(doc) != _DOC_KEYS:
        raise ValueError(f"{folder}/model.json: keys {sorted(doc)}, expected {sorted(_DOC_KEYS)}")
    with open(folder / "subsurface.json", encoding="utf-8") as f:
        sub = SubsurfaceParameters.from_dict(json.load(f))
    maps = {n: _read_exr(folder / f"{n}.exr") for n in ("albedo", "modulation", "normal",
                                                         "micro_normal")}
    brdf = _read_exr(folder / "brdf.exr") if doc["brdf_channels"] else {}
    if sorted(brdf) != doc["brdf_channels"]:
        raise ValueError(f"{folder}: brdf.exr channels {sorted(brdf)} != {doc['brdf_channels']}")
    model = FaceModel(
        albedo=_stack(maps["albedo"], _RGB, "albedo.exr"),
        normal=_stack(maps["normal"], _XYZ, "normal.exr"),
        micro_normal=_stack(maps["micro_normal"], _XYZ, "micro_normal.exr"),
        brdf=brdf, brdf_model=doc["brdf_model"], subsurface=sub, provenance=doc["provenance"],
        modulation=_stack(maps["modulation"], _RGB, "modulation.exr"), **_optional_parts(folder, doc))
    if list(model.shape) != doc["shape_px"]:
        raise ValueError(f"{folder}: maps are {model.shape}, model.json says {doc['shape_px']}")
    return model
