"""Stage 4 of ``dome process``: what needs the whole face.

In order (Weyrich 2006, Secs. 5.1-5.3):

1. normals: per-camera photometric normals blended (Sec. 5.1), corrected
   by the mesh's low frequencies (Nehab 2005, Sec. 3), refined positions
   (Nehab 2005, Sec. 4);
2. the specular pass on the corrected normals
   (:mod:`skin_model.pipeline.specular_refit`): albedo, lobes and the
   per-view micro-normals, on the normals the first pass could not know;
3. the spatially uniform Torrance-Sparrow fit (Fig. 7d) and the model
   choice per region by BIC (:mod:`skin_model.fit.model_select`);
4. lumitexels whose fit was declined filled from their neighbours.
"""

from __future__ import annotations

import time

import numpy as np

from skin_model.fit import FitStatus, fit_brdf_uniform
from skin_model.fit.brdf_fit import UniformSamples, fit_uniform_prepared, prepare_uniform
from skin_model.fit.fill import fill_from_neighbours
from skin_model.fit.model_select import Candidate, choose, per_lumitexel_candidate
from skin_model.normals import (PhotometricNormals, blend_micro_normals, blend_normals, correct_normals,
                                refine_positions, vertex_adjacency)
from skin_model.pipeline import stages
from skin_model.pipeline.specular_refit import refit_specular

ETA_SKIN = stages.DEFAULTS["eta"]
# A fit is trusted (and used to fill its neighbours) only if it is FITTED and physically
# plausible: a Torrance-Sparrow lobe reflects up to 4 rho_s Fr(0) at normal incidence, so
# rho_s > 1 / (4 Fr(0)) = 9.8 (eta 1.38) reflects more than it receives; a normalised
# Blinn-Phong lobe reflects rho_s.  Such fits come from a few lumitexels at the edge of
# visibility whose samples miss the highlight.
RHO_S_MAX = {"ts": 9.8, "bp": 1.0}
MODEL_CODES = {"per_vertex_torrance_sparrow": 0, "per_vertex_blinn_phong": 1, "uniform_torrance_sparrow": 2}
# the specular pass's normals (docs/processing.md measures it): "mesh" skips the pass
SPECULAR_NORMALS = ("mesh", "diffuse")
REFIT_KEYS = ("samples", "usable", "albedo", "micro", "micro_hit", "pool_vertex", "pool_n", "pool_wi", "pool_wo",
              "pool_fs")


def prepare_pool(pool: dict, model: str = "torrance_sparrow", eta: float = ETA_SKIN) -> UniformSamples:
    """Eq. 14's terms of every pooled sample (P one-sample lumitexels), for the face's and each region's fit."""
    return prepare_uniform(pool["pool_n"], pool["pool_wi"][:, None], pool["pool_wo"][:, None],
                           pool["pool_fs"][:, None], model=model, eta=eta)


def uniform_fit(pool: dict, mask: np.ndarray, model: str = "torrance_sparrow", eta: float = ETA_SKIN,
                prepared: UniformSamples | None = None):
    """Spatially uniform lobe (Fig. 7d) over the pooled samples selected by ``mask`` (P,).

    ``prepared`` (:func:`prepare_pool` of ``pool``, same model and eta) skips the preparation.
    """
    mask = np.asarray(mask)
    P = len(pool["pool_fs"])
    if mask.dtype == bool and mask.shape != (P,):
        raise ValueError(f"mask has shape {mask.shape}; the pool has {P} samples")
    whole = mask.dtype == bool and bool(mask.all())
    if prepared is not None:
        return fit_uniform_prepared(prepared if whole else prepared.take(np.nonzero(mask)[0] if mask.dtype == bool
                                                                         else mask))
    if whole:                                              # the whole pool: no masked copies
        return fit_brdf_uniform(pool["pool_n"], pool["pool_wi"][:, None], pool["pool_wo"][:, None],
                                pool["pool_fs"][:, None], model=model, eta=eta)
    n = np.ascontiguousarray(pool["pool_n"][mask])
    return fit_brdf_uniform(n, pool["pool_wi"][mask][:, None], pool["pool_wo"][mask][:, None],
                            pool["pool_fs"][mask][:, None], model=model, eta=eta)


def pool_by_region(pool_vertex: np.ndarray, labels: np.ndarray, eligible: np.ndarray):
    """The pooled samples grouped by the region of their vertex, eligible vertices only.

    Returns ``regions`` (sorted unique labels, as ``np.unique(labels)``),
    ``order`` (indices into the pool) and ``bounds`` (len(regions) + 1,):
    region ``regions[i]``'s samples are ``order[bounds[i]:bounds[i + 1]]``,
    in pool order -- the samples ``np.isin(pool_vertex, verts)`` selects for
    that region's eligible ``verts``, found by one stable sort instead of
    one search per region.
    """
    regions, code = np.unique(labels, return_inverse=True)
    R = len(regions)
    code = code.reshape(-1).astype(np.int16 if R < np.iinfo(np.int16).max else np.int64)
    pool_code = np.where(eligible[pool_vertex], code[pool_vertex], R)   # R: not eligible, sorted last
    order = np.argsort(pool_code, kind="stable")                       # stable: pool order in a region
    bounds = np.zeros(R + 2, np.int64)
    np.cumsum(np.bincount(pool_code, minlength=R + 1), out=bounds[1:])
    return regions, order[:bounds[R]], bounds[:R + 1]


def select_models(r: dict, labels: np.ndarray, names: dict, eta: float = ETA_SKIN,
                  prepared: UniformSamples | None = None) -> list:
    """Per region: per-vertex TS, per-vertex BP or one uniform TS, by BIC (Eq. 14 residuals).

    ``prepared`` (:func:`prepare_pool` of ``r``, Torrance-Sparrow at ``eta``) is reused if given.
    """
    has_bp = bool(np.isfinite(r["bp_rms"]).any())        # Blinn-Phong may be switched off (stages.DEFAULTS)
    both = np.isfinite(r["ts_rms"]) & ((np.isfinite(r["bp_rms"]) & (r["ts_n"] == r["bp_n"])) | (not has_bp))
    pool_v = r["pool_vertex"]
    in_pool = np.zeros(len(both), bool)
    in_pool[pool_v] = True
    regions, order, bounds = pool_by_region(pool_v, labels, both)
    pooled = prepared if prepared is not None else prepare_pool(r, eta=eta)
    grouped = pooled.take(order)                                          # each region one contiguous slice
    choices = []
    for i, label in enumerate(regions):
        verts = np.nonzero((labels == label) & both & in_pool)[0]
        if len(verts) == 0:
            continue
        uni = fit_uniform_prepared(grouped, slice(bounds[i], bounds[i + 1]))
        count = int(uni.n_samples)
        cands = [per_lumitexel_candidate("per_vertex_torrance_sparrow", r["ts_rms"][verts], r["ts_n"][verts])]
        if has_bp:
            cands.append(per_lumitexel_candidate("per_vertex_blinn_phong", r["bp_rms"][verts], r["bp_n"][verts]))
        cands.append(Candidate("uniform_torrance_sparrow", float(uni.rms) ** 2 * count, count, 2))
        choice = choose(names.get(int(label), str(label)), cands, len(verts))
        choices.append((int(label), choice, uni))
    return choices


def face_normals(mesh, r: dict, refine: bool) -> dict:
    """Blended photometric, Nehab-corrected and per-view micro-normals (and refined positions)."""
    avg = vertex_adjacency(mesh.faces, len(mesh.vertices))
    mesh_n = mesh.vertex_normals()
    ps = PhotometricNormals(r["ps_normals"], r["ps_albedo"], r["ps_view"], r["ps_rms"], None)
    w = ps.blend_weights()                                                 # Weyrich 2006, Sec. 5.1
    diffuse = blend_normals(ps.normals, w, avg)
    corrected = correct_normals(avg, mesh_n, diffuse)                       # Nehab 2005, Sec. 3
    out = {"avg": avg, "mesh": mesh_n, "blend_weights": w, "photometric": diffuse,
           "corrected": corrected, "refined": None}
    if refine:
        out["refined"] = refine_positions(mesh, corrected, mesh_normals=mesh_n)   # Nehab 2005, Sec. 4
    return out


def view_micro_normals(r: dict, nrm: dict) -> dict:
    """``micro`` (V, C, 3): the per-view micro-normals of the pass that fitted the lobes (the corrected
    normal where a view saw no highlight, NaN where it saw nothing) and ``micro_blended`` (V, 3)."""
    micro = np.where(r["micro_hit"][..., None], r["micro"], nrm["corrected"][:, None, :])
    micro = np.where(np.isfinite(r["micro"][..., :1]), micro, np.nan)
    return {"micro": micro, "micro_blended": blend_micro_normals(micro, nrm["blend_weights"])}


def specular_pass(store, folder, r: dict, nrm: dict, settings: dict, normals: str = "diffuse",
                  scheduler: str | None = None) -> dict:
    """``r`` with albedo, lobes and the uniform pool refitted on ``normals`` ("mesh" returns ``r``)."""
    if normals not in SPECULAR_NORMALS:
        raise ValueError(f"specular normals must be one of {SPECULAR_NORMALS}, got {normals!r}")
    if normals == "mesh":
        return r
    diffuse = np.where(np.isfinite(nrm["corrected"][:, :1]), nrm["corrected"], nrm["mesh"])
    new = refit_specular(store, folder, diffuse, settings, scheduler=scheduler)
    out = dict(r)
    for key in REFIT_KEYS + tuple(k for k in new if k.startswith(("ts_", "bp_"))):
        out[key] = new[key]
    out["timings"] = {k: r["timings"].get(k, 0.0) + new["timings"].get(k, 0.0) for k in r["timings"]}
    if "ts_status" in r:                                 # the first pass fitted lobes too (first_pass_lobes)
        out["first_pass"] = {k: r[k] for k in ("albedo", "ts_rho_s", "ts_shape", "ts_status")}
    return out


def fill_declined(r: dict, avg) -> tuple[dict, dict]:
    """Per-vertex lobes with declined fits filled from their neighbours, and how many were filled."""
    filled, fills = {}, {}
    for p, shape in (("ts", "m"), ("bp", "exponent")):
        fitted = (r[f"{p}_status"] == FitStatus.FITTED) & (r[f"{p}_rho_s"] <= RHO_S_MAX[p])
        fills[f"{p}_rho_s"], ring = fill_from_neighbours(avg, r[f"{p}_rho_s"], fitted)
        fills[f"{p}_{shape}"], _ = fill_from_neighbours(avg, r[f"{p}_shape"], fitted, log=True)
        filled[p] = int(np.sum(r["usable"] & (ring > 0)))
    return fills, filled


def face_stage(mesh, store, folder, r: dict, settings: dict, labels: np.ndarray, names: dict, *,
               refine: bool = True, specular_normals: str = "diffuse", scheduler: str | None = None,
               progress=print) -> dict:
    """Run steps 1-4 (module docstring); returns ``r`` (refitted), ``nrm``, ``uniform``, ``choices``,
    ``fills``, ``filled``, ``model`` (V,) and ``timings``."""
    timings = {}
    t = time.perf_counter()
    nrm = face_normals(mesh, r, refine)
    timings["normals_s"] = time.perf_counter() - t
    t = time.perf_counter()
    r = specular_pass(store, folder, r, nrm, settings, specular_normals, scheduler)
    nrm.update(view_micro_normals(r, nrm))
    timings["specular_pass_s"] = time.perf_counter() - t
    t = time.perf_counter()
    pooled = prepare_pool(r)                                  # once for the face and every region
    uniform = fit_uniform_prepared(pooled)
    choices = select_models(r, labels, names, prepared=pooled)
    fills, filled = fill_declined(r, nrm["avg"])
    model = np.full(len(mesh.vertices), -1, np.int8)
    for label, choice, _ in choices:
        model[labels == label] = MODEL_CODES[choice.chosen]
    timings["brdf_s"] = time.perf_counter() - t
    fitted = r["ts_status"] == FitStatus.FITTED
    progress(f"  BRDF ({specular_normals} normals): {fitted.sum()} lumitexels fitted per vertex; uniform "
             f"rho_s={uniform.rho_s:.4f} m={uniform.m:.4f}; "
             + "; ".join(f"{c.region}: {c.chosen}" for _, c, _ in choices))
    return {"r": r, "nrm": nrm, "uniform": uniform, "choices": choices, "fills": fills, "filled": filled,
            "model": model, "timings": timings}
