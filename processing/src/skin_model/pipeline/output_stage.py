"""Stage 5 of ``dome process``: texture atlas and EXR maps, per-vertex parameters, the stage report.

Everything is written into the run's ``.partial`` folder; the driver renames
it when complete, so an earlier result is never overwritten.
"""

from __future__ import annotations

import json

import numpy as np

from skin_model.fit import FitStatus
from skin_model.maps.face_maps import write_face_maps
from skin_model.pipeline.results import FaceResult, LobePass


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def _median(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def write_maps(partial, mesh, face: FaceResult, cameras: list, size: int, pipeline: str) -> dict:
    """The 2048 x 2048 EXR maps of albedo, lobes, diffuse and micro-normals (Weyrich 2006, Sec. 5)."""
    nrm = face.normals
    groups = {"albedo": {f"albedo.{c}": face.lobes.albedo[:, k] for k, c in enumerate("RGB")},
              "specular": {"ts.rho_s": face.ts.rho_s, "ts.m": face.ts.shape,
                           "bp.rho_s": face.bp.rho_s, "bp.exponent": face.bp.shape},
              "normals": {f"normal.{a}": nrm.corrected[:, k] for k, a in enumerate("XYZ")},
              "micro_normals": {f"micro.{a}": nrm.micro_blended[:, k] for k, a in enumerate("XYZ")}}
    for ci, cam in enumerate(cameras):
        groups["micro_normals"].update({f"{cam}.{a}": nrm.micro[:, ci, k] for k, a in enumerate("XYZ")})
    return write_face_maps(partial, mesh, groups, size=size, attributes={"facedome_pipeline": pipeline})


def _normals_report(face: FaceResult) -> dict:
    nrm, photometric, lobes = face.normals, face.vertices.photometric, face.lobes
    seen = np.isfinite(nrm.photometric[:, 0])
    grey_albedo = np.mean(lobes.albedo, axis=1)
    ps_albedo = np.full(len(seen), np.nan)
    have = np.any(np.isfinite(photometric.albedo), axis=1)
    ps_albedo[have] = np.nanmean(photometric.albedo[have], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = ps_albedo / grey_albedo
    hit = lobes.micro_hit
    have_micro = np.isfinite(lobes.micro[..., 0])
    return {
        "vertices_with_photometric_normal": int(seen.sum()),
        "cameras_per_vertex_median": _median(np.sum(np.isfinite(photometric.normals[seen, :, 0]), axis=1)),
        "photometric_vs_mesh_deg_median": _median(_angle_deg(nrm.photometric, nrm.mesh)),
        "corrected_vs_mesh_deg_median": _median(_angle_deg(nrm.corrected, nrm.mesh)),
        "photometric_rms_median": _median(photometric.rms),
        "photometric_over_eq9_albedo_median": _median(ratio),
        "micro_from_highlight_fraction": float(hit.sum() / max(have_micro.sum(), 1)),
        "micro_vs_diffuse_deg_median": _median(_angle_deg(lobes.micro[hit], nrm.corrected[np.nonzero(hit)[0]])),
    }


def _specular_pass_report(first: LobePass, final: LobePass) -> dict:
    """How much the specular pass moved the first pass's fits."""
    both = (first.ts.status == FitStatus.FITTED) & (final.ts.status == FitStatus.FITTED)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"fitted_first_pass": int(np.sum(first.ts.status == FitStatus.FITTED)),
                "fitted": int(np.sum(final.ts.status == FitStatus.FITTED)),
                "rho_s_change_median": _median(np.abs(final.ts.rho_s[both] / first.ts.rho_s[both] - 1)),
                "m_change_median": _median(np.abs(final.ts.shape[both] / first.ts.shape[both] - 1)),
                "albedo_change_median": _median(np.abs(final.albedo / first.albedo - 1))}


def stage_report(face: FaceResult, hdr_unusable: dict, maps) -> dict:
    """Per-stage quality figures that need no ground truth."""
    lobes = face.lobes
    grey_albedo = np.mean(lobes.albedo, axis=1)
    vals = list(hdr_unusable.values())
    rep = {
        "hdr": {"unusable_fraction_mean": float(np.mean(vals)) if vals else None,
                "unusable_fraction_max": float(np.max(vals)) if vals else None},
        "normals": _normals_report(face),
        "albedo": {"median": _median(grey_albedo),
                   "relative_mad": _median(np.abs(grey_albedo / np.nanmedian(grey_albedo) - 1.0))},
        "brdf": {"torrance_sparrow_rms_median": _median(lobes.ts.rms),
                 "blinn_phong_rms_median": _median(lobes.bp.rms),
                 "uniform_torrance_sparrow_rms": float(face.uniform.rms),
                 "status_counts": {"ts": lobes.ts.status_counts(), "bp": lobes.bp.status_counts()},
                 "filled_from_neighbours": {"ts": face.ts.filled, "bp": face.bp.filled}},
        "model_selection": [c.as_dict() for _, c, _ in face.choices],
        "maps": maps,
    }
    if face.first_pass is not None:
        rep["specular_pass"] = _specular_pass_report(face.first_pass, lobes)
    ref = face.normals.refined
    if ref is not None:
        rep["positions"] = {"displacement_rms_mm": float(np.sqrt(np.mean(ref.displacement_mm ** 2))),
                            "displacement_max_mm": float(np.max(np.abs(ref.displacement_mm))),
                            "cg_iterations": ref.iterations, "converged": bool(ref.converged),
                            "edge_normal_error_before_mm": ref.normal_error_before,
                            "edge_normal_error_after_mm": ref.normal_error_after}
    return rep


def write_vertex_params(partial, mesh, face: FaceResult, labels: np.ndarray, cameras: list) -> None:
    """``vertex_params.npz``: every per-vertex result, for the report and for research."""
    r, lobes, nrm = face.vertices, face.lobes, face.normals
    refined = nrm.refined.mesh.vertices if nrm.refined is not None else mesh.vertices
    np.savez_compressed(
        partial / "vertex_params.npz", albedo=lobes.albedo, rho_s=lobes.ts.rho_s, m=lobes.ts.shape,
        status=lobes.ts.status, samples=r.samples, vertices=mesh.vertices, normals=nrm.mesh,
        faces=mesh.faces, rho_s_filled=face.ts.rho_s, m_filled=face.ts.shape, bp_rho_s=lobes.bp.rho_s,
        bp_exponent=lobes.bp.shape, bp_status=lobes.bp.status, model=face.model, regions=labels,
        diffuse_normals=nrm.corrected, photometric_normals=nrm.photometric,
        camera_normals=r.photometric.normals.astype(np.float32), blend_weights=nrm.blend_weights.astype(np.float32),
        micro_normals=nrm.micro.astype(np.float32), micro_from_highlight=lobes.micro_hit,
        refined_vertices=refined, cameras=np.array(cameras))


def run_settings(face: FaceResult, preset: dict | None, **options) -> dict:
    """``summary.json``'s ``settings``: the preset, the run's options, the face stage's settings and every
    stage setting the chunks ran with (:data:`skin_model.pipeline.stages.DEFAULTS` as overridden)."""
    return {"preset": preset, **options, "face": dict(face.settings),
            "stage": {k: face.chunk_settings[k] for k in sorted(face.chunk_settings)}}


def summary_document(face: FaceResult, report: dict, session_uid, pipeline: str, V: int, chunks: int,
                     timings: dict, output: str, settings: dict | None = None) -> dict:
    """``summary.json``: the headline figures of one run, and the settings that produced them."""
    lobes, uniform = face.lobes, face.uniform
    usable, counts = face.vertices.usable, face.vertices.samples
    fitted = lobes.ts.status == FitStatus.FITTED
    bp_fitted = lobes.bp.status == FitStatus.FITTED
    return {
        "pipeline": pipeline, "session": session_uid, "vertices": int(V),
        "usable_vertices": int(usable.sum()),
        "samples_per_vertex_median": float(np.median(counts[usable])) if usable.any() else 0.0,
        "albedo_median": np.nanmedian(lobes.albedo[usable], axis=0).tolist() if usable.any() else None,
        "uniform_torrance_sparrow": {"rho_s": float(uniform.rho_s), "m": float(uniform.m),
                                     "rms": float(uniform.rms),
                                     "lumitexels_pooled": int(len(np.unique(lobes.pool.vertex)))},
        "per_vertex_fitted": int(fitted.sum()),
        "per_vertex_median": {"rho_s": float(np.median(lobes.ts.rho_s[fitted])) if fitted.any() else None,
                              "m": float(np.median(lobes.ts.shape[fitted])) if fitted.any() else None},
        "per_vertex_blinn_phong_median": {"rho_s": _median(lobes.bp.rho_s[bp_fitted]),
                                          "exponent": _median(lobes.bp.shape[bp_fitted])},
        "model_selection": {c.region: {"chosen": c.chosen, "reason": c.reason} for _, c, _ in face.choices},
        "hdr_unusable_fraction": report["hdr"]["unusable_fraction_mean"] or 0.0,
        "scheduler": face.vertices.scheduler, "chunks": chunks,
        "settings": settings,
        "stage_report": report,
        "timings_s": timings,
        "output": output,
    }


def write_summary(partial, summary: dict) -> None:
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
