"""Stage 5 of ``dome process``: texture atlas and EXR maps, per-vertex parameters, the stage report.

Everything is written into the run's ``.partial`` folder; the driver renames
it when complete, so an earlier result is never overwritten.
"""

from __future__ import annotations

import json

import numpy as np

from skin_model.fit import FitStatus
from skin_model.maps.face_maps import write_face_maps


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def _median(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def write_maps(partial, mesh, face: dict, cameras: list, size: int, pipeline: str) -> dict:
    """The 2048 x 2048 EXR maps of albedo, lobes, diffuse and micro-normals (Weyrich 2006, Sec. 5)."""
    r, nrm, fills = face["r"], face["nrm"], face["fills"]
    groups = {"albedo": {f"albedo.{c}": r["albedo"][:, k] for k, c in enumerate("RGB")},
              "specular": {"ts.rho_s": fills["ts_rho_s"], "ts.m": fills["ts_m"],
                           "bp.rho_s": fills["bp_rho_s"], "bp.exponent": fills["bp_exponent"]},
              "normals": {f"normal.{a}": nrm["corrected"][:, k] for k, a in enumerate("XYZ")},
              "micro_normals": {f"micro.{a}": nrm["micro_blended"][:, k] for k, a in enumerate("XYZ")}}
    for ci, cam in enumerate(cameras):
        groups["micro_normals"].update({f"{cam}.{a}": nrm["micro"][:, ci, k] for k, a in enumerate("XYZ")})
    return write_face_maps(partial, mesh, groups, size=size, attributes={"facedome_pipeline": pipeline})


def stage_report(face: dict, hdr_unusable: dict, maps) -> dict:
    """Per-stage quality figures that need no ground truth."""
    r, nrm, uniform, choices, filled = face["r"], face["nrm"], face["uniform"], face["choices"], face["filled"]
    seen = np.isfinite(nrm["photometric"][:, 0])
    grey_albedo = np.mean(r["albedo"], axis=1)
    ps_albedo = np.full(len(seen), np.nan)
    have = np.any(np.isfinite(r["ps_albedo"]), axis=1)
    ps_albedo[have] = np.nanmean(r["ps_albedo"][have], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = ps_albedo / grey_albedo
    hit = r["micro_hit"]
    have_micro = np.isfinite(r["micro"][..., 0])
    vals = list(hdr_unusable.values())
    rep = {
        "hdr": {"unusable_fraction_mean": float(np.mean(vals)) if vals else None,
                "unusable_fraction_max": float(np.max(vals)) if vals else None},
        "normals": {
            "vertices_with_photometric_normal": int(seen.sum()),
            "cameras_per_vertex_median": _median(np.sum(np.isfinite(r["ps_normals"][seen, :, 0]), axis=1)),
            "photometric_vs_mesh_deg_median": _median(_angle_deg(nrm["photometric"], nrm["mesh"])),
            "corrected_vs_mesh_deg_median": _median(_angle_deg(nrm["corrected"], nrm["mesh"])),
            "photometric_rms_median": _median(r["ps_rms"]),
            "photometric_over_eq9_albedo_median": _median(ratio),
            "micro_from_highlight_fraction": float(hit.sum() / max(have_micro.sum(), 1)),
            "micro_vs_diffuse_deg_median": _median(_angle_deg(r["micro"][hit], nrm["corrected"][np.nonzero(hit)[0]])),
        },
        "albedo": {"median": _median(grey_albedo),
                   "relative_mad": _median(np.abs(grey_albedo / np.nanmedian(grey_albedo) - 1.0))},
        "brdf": {"torrance_sparrow_rms_median": _median(r["ts_rms"]),
                 "blinn_phong_rms_median": _median(r["bp_rms"]),
                 "uniform_torrance_sparrow_rms": float(uniform.rms),
                 "status_counts": {p: {str(s): int(np.sum(r[f"{p}_status"] == s)) for s in range(4)}
                                   for p in ("ts", "bp")},
                 "filled_from_neighbours": filled},
        "model_selection": [c.as_dict() for _, c, _ in choices],
        "maps": maps,
    }
    first = r.get("first_pass")
    if first is not None:
        both = (first["ts_status"] == FitStatus.FITTED) & (r["ts_status"] == FitStatus.FITTED)
        with np.errstate(invalid="ignore", divide="ignore"):
            rep["specular_pass"] = {
                "fitted_first_pass": int(np.sum(first["ts_status"] == FitStatus.FITTED)),
                "fitted": int(np.sum(r["ts_status"] == FitStatus.FITTED)),
                "rho_s_change_median": _median(np.abs(r["ts_rho_s"][both] / first["ts_rho_s"][both] - 1)),
                "m_change_median": _median(np.abs(r["ts_shape"][both] / first["ts_shape"][both] - 1)),
                "albedo_change_median": _median(np.abs(r["albedo"] / first["albedo"] - 1))}
    ref = nrm["refined"]
    if ref is not None:
        rep["positions"] = {"displacement_rms_mm": float(np.sqrt(np.mean(ref.displacement_mm ** 2))),
                            "displacement_max_mm": float(np.max(np.abs(ref.displacement_mm))),
                            "cg_iterations": ref.iterations, "converged": bool(ref.converged),
                            "edge_normal_error_before_mm": ref.normal_error_before,
                            "edge_normal_error_after_mm": ref.normal_error_after}
    return rep


def write_vertex_params(partial, mesh, face: dict, labels: np.ndarray, cameras: list) -> None:
    """``vertex_params.npz``: every per-vertex result, for the report and for research."""
    r, nrm, fills = face["r"], face["nrm"], face["fills"]
    refined = nrm["refined"].mesh.vertices if nrm["refined"] is not None else mesh.vertices
    np.savez_compressed(
        partial / "vertex_params.npz", albedo=r["albedo"], rho_s=r["ts_rho_s"], m=r["ts_shape"],
        status=r["ts_status"], samples=r["samples"], vertices=mesh.vertices, normals=nrm["mesh"],
        faces=mesh.faces, rho_s_filled=fills["ts_rho_s"], m_filled=fills["ts_m"], bp_rho_s=r["bp_rho_s"],
        bp_exponent=r["bp_shape"], bp_status=r["bp_status"], model=face["model"], regions=labels,
        diffuse_normals=nrm["corrected"], photometric_normals=nrm["photometric"],
        camera_normals=r["ps_normals"].astype(np.float32), blend_weights=nrm["blend_weights"].astype(np.float32),
        micro_normals=nrm["micro"].astype(np.float32), micro_from_highlight=r["micro_hit"],
        refined_vertices=refined, cameras=np.array(cameras))


def summary_document(face: dict, report: dict, session_uid, pipeline: str, V: int, chunks: int,
                     timings: dict, output: str) -> dict:
    """``summary.json``: the headline figures of one run."""
    r, uniform, choices = face["r"], face["uniform"], face["choices"]
    usable, counts = r["usable"], r["samples"]
    fitted = r["ts_status"] == FitStatus.FITTED
    return {
        "pipeline": pipeline, "session": session_uid, "vertices": int(V),
        "usable_vertices": int(usable.sum()),
        "samples_per_vertex_median": float(np.median(counts[usable])) if usable.any() else 0.0,
        "albedo_median": np.nanmedian(r["albedo"][usable], axis=0).tolist() if usable.any() else None,
        "uniform_torrance_sparrow": {"rho_s": float(uniform.rho_s), "m": float(uniform.m),
                                     "rms": float(uniform.rms),
                                     "lumitexels_pooled": int(len(np.unique(r["pool_vertex"])))},
        "per_vertex_fitted": int(fitted.sum()),
        "per_vertex_median": {"rho_s": float(np.median(r["ts_rho_s"][fitted])) if fitted.any() else None,
                              "m": float(np.median(r["ts_shape"][fitted])) if fitted.any() else None},
        "per_vertex_blinn_phong_median": {
            "rho_s": _median(r["bp_rho_s"][r["bp_status"] == FitStatus.FITTED]),
            "exponent": _median(r["bp_shape"][r["bp_status"] == FitStatus.FITTED])},
        "model_selection": {c.region: {"chosen": c.chosen, "reason": c.reason} for _, c, _ in choices},
        "hdr_unusable_fraction": report["hdr"]["unusable_fraction_mean"] or 0.0,
        "scheduler": r["scheduler"], "chunks": chunks,
        "stage_report": report,
        "timings_s": timings,
        "output": output,
    }


def write_summary(partial, summary: dict) -> None:
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
