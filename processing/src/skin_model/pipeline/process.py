"""``dome process SESSION``: from a stored session to albedo, BRDF, normals and maps.

Stages (Weyrich 2006, Secs. 4-5.3):

1. mesh: read (OBJ/PLY), clean, optionally Loop-subdivide to a target size;
2. HDR merge and lumitexels (Eq. 8), streamed camera by camera into a
   chunked Zarr store (:mod:`skin_model.pipeline.chunks`);
3. per vertex chunk, in process or on a Dask cluster
   (:mod:`skin_model.pipeline.scaleout`): albedo (Eq. 9), specular residual
   (Eq. 10), Torrance-Sparrow and Blinn-Phong fits (Eq. 14), photometric
   stereo per camera, per-view micro-normals;
4. over the face: spatially uniform fits, filling of declined lumitexels
   from their neighbours, model choice per region (BIC), blended and
   Nehab-corrected diffuse normals, refined positions;
5. texture atlas and 2048 x 2048 EXR maps; a per-stage report.

Results go to ``derivatives/skin_model-<version>-<time>/`` of the session, a
new folder every run, built under a ``.partial`` name and renamed when
complete: an earlier result is never overwritten.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import time
from pathlib import Path

import numpy as np

from skin_model.errors import ProcessingError
from skin_model.fit import fit_brdf_uniform
from skin_model.fit.fill import fill_from_neighbours
from skin_model.fit.model_select import choose, per_lumitexel_candidate, Candidate
from skin_model.geometry.clean import clean_mesh
from skin_model.geometry.ply import read_mesh
from skin_model.geometry.subdivide import subdivide_to
from skin_model.io.calibration import LightCalibration, read_camera_levels, read_cameras
from skin_model.io.session import Session, SessionDataError
from skin_model.maps.face_maps import write_face_maps
from skin_model.normals import (PhotometricNormals, blend_micro_normals, blend_normals,
                                correct_normals, refine_positions, vertex_adjacency)
from skin_model.pipeline import stages
from skin_model.pipeline.lumitexels import write_lumitexels
from skin_model.pipeline.scaleout import map_chunks

PIPELINE = "skin_model-0.2"
ETA_SKIN = stages.DEFAULTS["eta"]
MIN_SAMPLES = stages.DEFAULTS["min_samples"]
# Eq. 9's stable minimum discards the k smallest ratios.  k is a fraction of the
# lumitexel size, not a constant: discarding 5 of 30 samples (the demo dome) would
# pick a ratio that already carries specular light, while 1% of ~900 samples
# (the paper's dome) still rejects the few outliers a lumitexel has.
ALBEDO_DISCARD_FRACTION = stages.DEFAULTS["albedo_discard_fraction"]
# A fit is trusted (and used to fill its neighbours) only if it is FITTED and physically
# plausible: a Torrance-Sparrow lobe reflects up to 4 rho_s Fr(0) at normal incidence, so
# rho_s > 1 / (4 Fr(0)) = 9.8 (eta 1.38) reflects more than it receives; a normalised
# Blinn-Phong lobe reflects rho_s.  Such fits come from a few lumitexels at the edge of
# visibility whose samples miss the highlight.
RHO_S_MAX = {"ts": 9.8, "bp": 1.0}
MODEL_CODES = {"per_vertex_torrance_sparrow": 0, "per_vertex_blinn_phong": 1, "uniform_torrance_sparrow": 2}


def uniform_fit(pool: dict, mask: np.ndarray, model: str = "torrance_sparrow", eta: float = ETA_SKIN):
    """Spatially uniform lobe (Fig. 7d) over the pooled samples selected by ``mask`` (P,)."""
    n = np.ascontiguousarray(pool["pool_n"][mask])
    return fit_brdf_uniform(n, pool["pool_wi"][mask][:, None], pool["pool_wo"][mask][:, None],
                            pool["pool_fs"][mask][:, None], model=model, eta=eta)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


def _median(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def select_models(r: dict, labels: np.ndarray, names: dict, eta: float = ETA_SKIN) -> list:
    """Per region: per-vertex TS, per-vertex BP or one uniform TS, by BIC (Eq. 14 residuals)."""
    both = np.isfinite(r["ts_rms"]) & np.isfinite(r["bp_rms"]) & (r["ts_n"] == r["bp_n"])
    pool_v = r["pool_vertex"]
    in_pool = np.zeros(len(both), bool)
    in_pool[pool_v] = True
    choices = []
    for label in np.unique(labels):
        verts = np.nonzero((labels == label) & both & in_pool)[0]
        if len(verts) == 0:
            continue
        mask = np.isin(pool_v, verts)
        uni = uniform_fit(r, mask, eta=eta)
        count = int(uni.n_samples)
        cands = [per_lumitexel_candidate("per_vertex_torrance_sparrow", r["ts_rms"][verts], r["ts_n"][verts]),
                 per_lumitexel_candidate("per_vertex_blinn_phong", r["bp_rms"][verts], r["bp_n"][verts]),
                 Candidate("uniform_torrance_sparrow", float(uni.rms) ** 2 * count, count, 2)]
        choice = choose(names.get(int(label), str(label)), cands, len(verts))
        choices.append((int(label), choice, uni))
    return choices


def _normals(mesh, r: dict, refine: bool) -> dict:
    avg = vertex_adjacency(mesh.faces, len(mesh.vertices))
    mesh_n = mesh.vertex_normals()
    ps = PhotometricNormals(r["ps_normals"], r["ps_albedo"], r["ps_view"], r["ps_rms"], None)
    w = ps.blend_weights()                                                 # Weyrich 2006, Sec. 5.1
    diffuse = blend_normals(ps.normals, w, avg)
    corrected = correct_normals(avg, mesh_n, diffuse)                       # Nehab 2005, Sec. 3
    micro = np.where(r["micro_hit"][..., None], r["micro"], corrected[:, None, :])
    micro = np.where(np.isfinite(r["micro"][..., :1]), micro, np.nan)
    out = {"avg": avg, "mesh": mesh_n, "blend_weights": w, "photometric": diffuse,
           "corrected": corrected, "micro": micro, "micro_blended": blend_micro_normals(micro, w),
           "refined": None}
    if refine:
        out["refined"] = refine_positions(mesh, corrected, mesh_normals=mesh_n)   # Nehab 2005, Sec. 4
    return out


def _report(r, nrm, lt_unusable, uniform, choices, filled, maps) -> dict:
    """Per-stage quality figures that need no ground truth."""
    seen = np.isfinite(nrm["photometric"][:, 0])
    grey_albedo = np.mean(r["albedo"], axis=1)
    ps_albedo = np.full(len(seen), np.nan)
    have = np.any(np.isfinite(r["ps_albedo"]), axis=1)
    ps_albedo[have] = np.nanmean(r["ps_albedo"][have], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = ps_albedo / grey_albedo
    hit = r["micro_hit"]
    have_micro = np.isfinite(r["micro"][..., 0])
    rep = {
        "hdr": {"unusable_fraction_mean": float(np.mean(list(lt_unusable.values()))) if lt_unusable else None,
                "unusable_fraction_max": float(np.max(list(lt_unusable.values()))) if lt_unusable else None},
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
    ref = nrm["refined"]
    if ref is not None:
        rep["positions"] = {"displacement_rms_mm": float(np.sqrt(np.mean(ref.displacement_mm ** 2))),
                            "displacement_max_mm": float(np.max(np.abs(ref.displacement_mm))),
                            "cg_iterations": ref.iterations, "converged": bool(ref.converged),
                            "edge_normal_error_before_mm": ref.normal_error_before,
                            "edge_normal_error_after_mm": ref.normal_error_after}
    return rep


def _open(session_path):
    session = Session.open(session_path)
    man = session.manifest
    missing = session.missing()
    if missing:
        raise SessionDataError(
            f"the session is missing {len(missing)} frames (first: camera {missing[0][0]}, "
            f"step {missing[0][1]}); nothing was processed")
    try:
        calib = session.path / man["calibration"]["folder"]
        scan = session.path / man["scan"]
    except KeyError as exc:
        raise SessionDataError(f"session.json has no {exc.args[0]} entry") from exc
    return session, calib, scan


def process_session(session_path, out: Path | None = None, progress=print, *, scheduler: str | None = None,
                    chunk_vertices: int = 4096, target_vertices: int | None = None, map_size: int = 2048,
                    regions: np.ndarray | None = None, region_names: dict | None = None,
                    max_uniform_lumitexels: int = 16384, refine: bool = True, write_maps: bool = True) -> dict:
    """Run every stage on one session; returns the summary it also writes.

    Parameters
    ----------
    session_path : str or Path
    out : Path, optional
        Output folder (must not exist); default a new ``derivatives/`` folder.
    progress : callable
        Receives one line of text per stage.
    scheduler : str, optional
        Dask ``distributed`` scheduler address; default in process.
    chunk_vertices : int, default 4096
        Vertices per chunk of the lumitexel store (bounds the memory of a stage).
    target_vertices : int, optional
        Loop-subdivide the cleaned scan to about this many vertices (the paper: 700k-900k).
    map_size : int, default 2048
    regions : ndarray of shape (V,), optional
        Region label per vertex of the processed mesh for the model choice; default one region.
    region_names : dict of int -> str, optional
    max_uniform_lumitexels : int, default 16384
        Lumitexels (every ``stride``-th vertex) pooled for the uniform fits.
    refine : bool, default True
        Solve Nehab's system for refined positions.
    write_maps : bool, default True
    """
    t_start = time.perf_counter()
    session, calib, scan = _open(session_path)
    cameras = read_cameras(calib / "cameras.json")
    levels = read_camera_levels(calib / "cameras.json")
    lights = LightCalibration.read(calib / "lights.json")
    folder = Path(out or session.path / "derivatives" / (
        f"{PIPELINE}-{_dt.datetime.now(_dt.timezone.utc):%Y%m%dT%H%M%S%fZ}"))
    partial = folder.with_name(folder.name + ".partial")
    if folder.exists() or partial.exists():
        raise ProcessingError(f"{folder} exists already; results are never overwritten")
    timings = {}
    t = time.perf_counter()
    mesh, clean_report = clean_mesh(read_mesh(scan))
    if target_vertices:
        mesh = subdivide_to(mesh, int(target_vertices), progress=lambda s: progress("  " + s))
    timings["mesh_s"] = time.perf_counter() - t
    progress(f"  mesh: {clean_report}")
    V = len(mesh.vertices)
    if regions is not None and len(regions) != V:
        raise ProcessingError(f"regions has {len(regions)} labels for a mesh of {V} vertices")
    labels = np.zeros(V, np.int64) if regions is None else np.asarray(regions, np.int64)
    names = region_names or ({0: "face"} if regions is None else {})

    t = time.perf_counter()
    progress(f"  lumitexels: {V} vertices x {len(session.cameras)} cameras x {len(session.leds)} LEDs")
    partial.mkdir(parents=True)
    store = write_lumitexels(session, cameras, levels, lights, mesh, partial / "lumitexels.zarr",
                             chunk_vertices=chunk_vertices)
    timings["lumitexels_s"] = time.perf_counter() - t
    counts = store.samples()
    ok = counts >= MIN_SAMPLES
    k_discard = max(1, int(ALBEDO_DISCARD_FRACTION * np.median(counts[ok]))) if ok.any() else 1
    settings = {"k_discard": k_discard, "uniform_stride": max(1, math.ceil(V / max_uniform_lumitexels))}
    r = map_chunks(store, settings, scheduler=scheduler)
    for key in ("albedo_s", "brdf_s", "normals_s", "read_s"):
        timings[key] = r["timings"][key]
    timings["chunk_stage_wall_s"] = r["wall_s"]
    usable = r["usable"]
    progress(f"  albedo: {usable.sum()} of {V} vertices have >= {MIN_SAMPLES} samples; "
             f"{len(store.ranges())} chunks {r['scheduler']}")

    t = time.perf_counter()
    uniform = uniform_fit(r, np.ones(len(r["pool_fs"]), bool))
    choices = select_models(r, labels, names)
    timings["brdf_s"] += time.perf_counter() - t
    avg = vertex_adjacency(mesh.faces, V)
    filled, fills = {}, {}
    for p, shape in (("ts", "m"), ("bp", "exponent")):
        fitted = (r[f"{p}_status"] == 0) & (r[f"{p}_rho_s"] <= RHO_S_MAX[p])
        fills[f"{p}_rho_s"], ring = fill_from_neighbours(avg, r[f"{p}_rho_s"], fitted)
        fills[f"{p}_{shape}"], _ = fill_from_neighbours(avg, r[f"{p}_shape"], fitted, log=True)
        filled[p] = int(np.sum(usable & (ring > 0)))
    model = np.full(V, -1, np.int8)
    for label, choice, uni in choices:
        model[labels == label] = MODEL_CODES[choice.chosen]
    fitted = r["ts_status"] == 0
    progress(f"  BRDF: {fitted.sum()} lumitexels fitted per vertex; uniform rho_s={uniform.rho_s:.4f} "
             f"m={uniform.m:.4f}; " + "; ".join(f"{c.region}: {c.chosen}" for _, c, _ in choices))

    t = time.perf_counter()
    nrm = _normals(mesh, r, refine)
    timings["normals_s"] += time.perf_counter() - t
    maps = None
    if write_maps:
        groups = {"albedo": {f"albedo.{c}": r["albedo"][:, k] for k, c in enumerate("RGB")},
                  "specular": {"ts.rho_s": fills["ts_rho_s"], "ts.m": fills["ts_m"],
                               "bp.rho_s": fills["bp_rho_s"], "bp.exponent": fills["bp_exponent"]},
                  "normals": {f"normal.{a}": nrm["corrected"][:, k] for k, a in enumerate("XYZ")},
                  "micro_normals": {f"micro.{a}": nrm["micro_blended"][:, k] for k, a in enumerate("XYZ")}}
        for ci, cam in enumerate(store.cameras):
            groups["micro_normals"].update({f"{cam}.{a}": nrm["micro"][:, ci, k] for k, a in enumerate("XYZ")})
        maps = write_face_maps(partial, mesh, groups, size=map_size, attributes={"facedome_pipeline": PIPELINE})
        timings["maps_s"] = maps["seconds"]
    report = _report(r, nrm, store.hdr_unusable(), uniform, choices, filled, maps)
    report["mesh"] = clean_report.as_dict()

    st = r["ts_status"]
    refined = nrm["refined"].mesh.vertices if nrm["refined"] is not None else mesh.vertices
    np.savez_compressed(
        partial / "vertex_params.npz", albedo=r["albedo"], rho_s=r["ts_rho_s"], m=r["ts_shape"], status=st,
        samples=r["samples"], vertices=mesh.vertices, normals=nrm["mesh"], faces=mesh.faces,
        rho_s_filled=fills["ts_rho_s"], m_filled=fills["ts_m"], bp_rho_s=r["bp_rho_s"],
        bp_exponent=r["bp_shape"], bp_status=r["bp_status"], model=model, regions=labels,
        diffuse_normals=nrm["corrected"], photometric_normals=nrm["photometric"],
        camera_normals=r["ps_normals"].astype(np.float32), blend_weights=nrm["blend_weights"].astype(np.float32),
        micro_normals=nrm["micro"].astype(np.float32), micro_from_highlight=r["micro_hit"],
        refined_vertices=refined, cameras=np.array(store.cameras))
    summary = {
        "pipeline": PIPELINE, "session": session.manifest.get("uid"), "vertices": int(V),
        "usable_vertices": int(usable.sum()),
        "samples_per_vertex_median": float(np.median(counts[usable])) if usable.any() else 0.0,
        "albedo_median": np.nanmedian(r["albedo"][usable], axis=0).tolist() if usable.any() else None,
        "uniform_torrance_sparrow": {"rho_s": float(uniform.rho_s), "m": float(uniform.m),
                                     "rms": float(uniform.rms), "lumitexels_pooled": int(len(np.unique(r["pool_vertex"])))},
        "per_vertex_fitted": int(fitted.sum()),
        "per_vertex_median": {"rho_s": float(np.median(r["ts_rho_s"][fitted])) if fitted.any() else None,
                              "m": float(np.median(r["ts_shape"][fitted])) if fitted.any() else None},
        "per_vertex_blinn_phong_median": {
            "rho_s": _median(r["bp_rho_s"][r["bp_status"] == 0]),
            "exponent": _median(r["bp_shape"][r["bp_status"] == 0])},
        "model_selection": {c.region: {"chosen": c.chosen, "reason": c.reason} for _, c, _ in choices},
        "hdr_unusable_fraction": report["hdr"]["unusable_fraction_mean"] or 0.0,
        "scheduler": r["scheduler"], "chunks": len(store.ranges()),
        "stage_report": report,
        "timings_s": {**timings, "total_s": time.perf_counter() - t_start},
        "output": str(folder),
    }
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    partial.rename(folder)
    return summary
