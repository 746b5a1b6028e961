"""The face model package assembled from a processing run's maps and the subsurface stage.

``dome process`` writes the texture maps (``albedo.exr``, ``normals.exr``,
``micro_normals.exr``, ``specular.exr``) into its derivatives folder; the
subsurface stage gives sigma_a, sigma_s' and sigma_tr.  Together with the
modulation texture M of Eq. 7 they are the complete model of Weyrich 2006,
Section 4, written as one package by :func:`write_face_model`.

For rendering, the package also takes the run's geometry (``atlas.npz``: the
per-corner uv of the maps, and ``vertex_params.npz``: the mesh the maps were
baked on and its region labels) as ``mesh.npz``, the per-camera micro-normal
maps (the ``<camera>.X/Y/Z`` channels of ``micro_normals.exr``), the maps of
the other BRDF model and the spatially uniform Torrance-Sparrow fit of
``summary.json``: everything the comparison of Fig. 7 renders.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.maps.exr import read_exr
from skin_model.model.face_mesh import FaceMesh, face_mesh_from_atlas
from skin_model.model.face_model import FaceModel, write_face_model
from skin_model.model.modulation import SubsurfaceParameters


def _stack(channels: dict, names) -> np.ndarray:
    return np.stack([channels[n] for n in names], axis=-1)


_PREFIX = {"torrance_sparrow": "ts", "blinn_phong": "bp"}


def run_mesh(derivatives) -> FaceMesh | None:
    """The mesh of a run with one uv per vertex, or None when the run wrote no atlas."""
    d = Path(derivatives)
    if not (d / "atlas.npz").exists() or not (d / "vertex_params.npz").exists():
        return None
    with np.load(d / "atlas.npz") as atlas, np.load(d / "vertex_params.npz") as params:
        if not np.array_equal(atlas["faces"], params["faces"]):
            raise ValueError(f"{d}: atlas.npz and vertex_params.npz have different faces")
        return face_mesh_from_atlas(params["vertices"], params["faces"], atlas["uv"], params["regions"])


def _micro_views(micro: dict) -> dict:
    cams = sorted({k.rsplit(".", 1)[0] for k in micro} - {"micro"})
    return {c: _stack(micro, (f"{c}.X", f"{c}.Y", f"{c}.Z")) for c in cams
            if all(f"{c}.{a}" in micro for a in "XYZ")}


def face_model_from_run(derivatives, subsurface: dict, brdf_model: str = "torrance_sparrow") -> FaceModel:
    """A :class:`FaceModel` from a derivatives folder and a subsurface-stage document."""
    d = Path(derivatives)
    albedo, _ = read_exr(d / "albedo.exr")
    normals, _ = read_exr(d / "normals.exr")
    micro, _ = read_exr(d / "micro_normals.exr")
    spec, _ = read_exr(d / "specular.exr")
    maps_of = lambda model: {k.split(".", 1)[1]: v for k, v in spec.items()  # noqa: E731
                             if k.startswith(_PREFIX[model] + ".")}
    brdf = maps_of(brdf_model)
    others = {m: maps_of(m) for m in _PREFIX if m != brdf_model and maps_of(m)}
    sub = SubsurfaceParameters(np.asarray(subsurface["sigma_a"]), np.asarray(subsurface["sigma_s_prime"]),
                               np.asarray(subsurface["sigma_tr"]), np.asarray(subsurface["alpha_avg"]),
                               float(subsurface.get("eta", 1.38)), str(subsurface.get("sigma_tr_source")))
    summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
    provenance = {"derivatives": summary.get("output") or str(d),     # the run's final name, not .partial
                  "pipeline": summary.get("pipeline"), "session": summary.get("session"),
                  "subsurface": {k: subsurface[k] for k in ("model", "sigma_tr_source", "sites")}}
    uniform = summary.get("uniform_torrance_sparrow")
    uniform_brdf = {"torrance_sparrow": {"rho_s": uniform["rho_s"], "m": uniform["m"]}} if uniform else {}
    return FaceModel(albedo=_stack(albedo, ("albedo.R", "albedo.G", "albedo.B")),
                     normal=_stack(normals, ("normal.X", "normal.Y", "normal.Z")),
                     micro_normal=_stack(micro, ("micro.X", "micro.Y", "micro.Z")),
                     brdf=brdf, brdf_model=brdf_model, subsurface=sub, provenance=provenance,
                     mesh=run_mesh(d), micro_normal_views=_micro_views(micro), other_brdfs=others,
                     uniform_brdf=uniform_brdf)


def write_face_model_package(derivatives, subsurface: dict) -> Path:
    """``<derivatives>/face_model/``: the exportable package (never overwritten)."""
    model = face_model_from_run(derivatives, subsurface)
    return write_face_model(Path(derivatives) / "face_model", model)
