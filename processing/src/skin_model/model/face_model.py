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
``model.json``         schema, map shape, BRDF model name, provenance
=====================  =====================================================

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

from skin_model.model.modulation import SubsurfaceParameters, modulation_texture

__all__ = ["FaceModel", "write_face_model", "read_face_model", "SCHEMA"]

SCHEMA = "facedome.face-model/1"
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
    """

    albedo: np.ndarray
    normal: np.ndarray
    micro_normal: np.ndarray
    brdf: dict
    brdf_model: str
    subsurface: SubsurfaceParameters
    provenance: dict = field(default_factory=dict)
    modulation: np.ndarray | None = None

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
        with open(tmp / "subsurface.json", "w", encoding="utf-8") as f:
            json.dump(model.subsurface.to_dict(), f, indent=1)
        doc = {"schema": SCHEMA, "shape_px": list(model.shape), "brdf_model": model.brdf_model,
               "brdf_channels": sorted(model.brdf), "provenance": model.provenance}
        with open(tmp / "model.json", "w", encoding="utf-8") as f:
            json.dump(doc, f, indent=1)
        os.rename(tmp, folder)  # fails if someone created it meanwhile
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def read_face_model(folder) -> FaceModel:
    """Read a folder written by :func:`write_face_model` (exact float32 round trip)."""
    folder = Path(folder)
    with open(folder / "model.json", encoding="utf-8") as f:
        doc = json.load(f)
    if doc.get("schema") != SCHEMA:
        raise ValueError(f"{folder}: schema {doc.get('schema')!r}, expected {SCHEMA!r}")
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
        modulation=_stack(maps["modulation"], _RGB, "modulation.exr"))
    if list(model.shape) != doc["shape_px"]:
        raise ValueError(f"{folder}: maps are {model.shape}, model.json says {doc['shape_px']}")
    return model
