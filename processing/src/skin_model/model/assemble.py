"""The face model package assembled from a processing run's maps and the subsurface stage.

``dome process`` writes the texture maps (``albedo.exr``, ``normals.exr``,
``micro_normals.exr``, ``specular.exr``) into its derivatives folder; the
subsurface stage gives sigma_a, sigma_s' and sigma_tr.  Together with the
modulation texture M of Eq. 7 they are the complete model of Weyrich 2006,
Section 4, written as one package by :func:`write_face_model`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from skin_model.maps.exr import read_exr
from skin_model.model.face_model import FaceModel, write_face_model
from skin_model.model.modulation import SubsurfaceParameters


def _stack(channels: dict, names) -> np.ndarray:
    return np.stack([channels[n] for n in names], axis=-1)


def face_model_from_run(derivatives, subsurface: dict, brdf_model: str = "torrance_sparrow") -> FaceModel:
    """A :class:`FaceModel` from a derivatives folder and a subsurface-stage document."""
    d = Path(derivatives)
    albedo, _ = read_exr(d / "albedo.exr")
    normals, _ = read_exr(d / "normals.exr")
    micro, _ = read_exr(d / "micro_normals.exr")
    spec, _ = read_exr(d / "specular.exr")
    prefix = "ts" if brdf_model == "torrance_sparrow" else "bp"
    brdf = {k.split(".", 1)[1]: v for k, v in spec.items() if k.startswith(prefix + ".")}
    sub = SubsurfaceParameters(np.asarray(subsurface["sigma_a"]), np.asarray(subsurface["sigma_s_prime"]),
                               np.asarray(subsurface["sigma_tr"]), np.asarray(subsurface["alpha_avg"]),
                               float(subsurface.get("eta", 1.38)), str(subsurface.get("sigma_tr_source")))
    summary = json.loads((d / "summary.json").read_text()) if (d / "summary.json").exists() else {}
    provenance = {"derivatives": str(d), "pipeline": summary.get("pipeline"), "session": summary.get("session"),
                  "subsurface": {k: subsurface[k] for k in ("model", "sigma_tr_source", "sites")}}
    return FaceModel(albedo=_stack(albedo, ("albedo.R", "albedo.G", "albedo.B")),
                     normal=_stack(normals, ("normal.X", "normal.Y", "normal.Z")),
                     micro_normal=_stack(micro, ("micro.X", "micro.Y", "micro.Z")),
                     brdf=brdf, brdf_model=brdf_model, subsurface=sub, provenance=provenance)


def write_face_model_package(derivatives, subsurface: dict) -> Path:
    """``<derivatives>/face_model/``: the exportable package (never overwritten)."""
    model = face_model_from_run(derivatives, subsurface)
    return write_face_model(Path(derivatives) / "face_model", model)
