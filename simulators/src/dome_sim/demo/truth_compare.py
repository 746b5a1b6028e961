"""Recovered against true: the per-region table of the simulated day's report.

Only the simulator knows the truth, so the comparison lives here, not in
processing.  Processing works on the scanner's mesh (noise, holes and fins
included), so each processed vertex is matched to the nearest vertex of the
clean head (``truth/face/mesh.npz``), whose region label, albedo, rho_s, m,
normal and sigma_tr are the truth for it (``truth/face/vertex_truth.npz``).

Per region the table gives the median over vertices of the absolute
relative error of albedo (the mean over R, G, B), of rho_s and of m (the
per-vertex Torrance-Sparrow fit, vertices whose fit converged), the median
angle between the recovered diffuse normal and the true smooth normal, and
sigma_tr: the face model's (uniform, Sec. 5.4) against the region's median
true sigma_tr.  A region with fewer than :data:`MIN_VERTICES` usable
vertices is listed but not judged.

Tolerances are the acceptance figures of issue 11 (albedo 2 %, rho_s 10 %, m
10 %, normals 2 degrees).  What the noise alone allows, for comparison:
with 4 electrons per count a lit skin pixel of the long exposure at ~1000
counts above black carries 1.6 % shot noise (the read noise of 1.5 counts is
negligible there), and the HDR merge, the camera-to-vertex resampling and
the Eq. 9 minimum over a vertex's ~10-40 samples (of which the lowest few
are discarded) average that down to about 0.5 %, but bias the minimum low by
about one sigma of a sample: so about 1 % of albedo error is noise, and 2 %
leaves a factor of two.  rho_s and m rest on the few samples near a
highlight (a handful per vertex at 150 LEDs x 16 cameras); their fit scatter
is several percent per vertex from noise alone, inside 10 %.  A 1 % intensity
error per sample gives ~0.5 degrees of photometric-stereo normal error, so 2
degrees is four times the noise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

MIN_VERTICES = 30
TOLERANCES = {"albedo": 0.02, "rho_s": 0.10, "m": 0.10, "normal_deg": 2.0}


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _median(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None


def region_table(params: dict, truth_dir: Path, region_names: dict, sigma_tr_model=None) -> list[dict]:
    """One row per face region (plus ``all``): sample counts, median errors, verdicts.

    Parameters
    ----------
    params : the processing run's ``vertex_params.npz`` as a dict
    truth_dir : ``truth/face`` of the session
    region_names : label (int) -> name
    sigma_tr_model : ndarray (3,), the face model's sigma_tr, mm^-1, or None
    """
    mesh = np.load(truth_dir / "mesh.npz")
    vt = np.load(truth_dir / "vertex_truth.npz")
    _, nearest = cKDTree(mesh["vertices_mm"]).query(params["vertices"])
    labels = mesh["labels"][nearest]
    albedo_t, rho_t, m_t = vt["albedo"][nearest], vt["rho_s"][nearest], vt["m"][nearest]
    normal_t = _unit(mesh["normals"][nearest])
    sigma_t = vt["sigma_tr_per_mm"][nearest]
    albedo = params["albedo"]
    usable = np.all(np.isfinite(albedo), axis=1)
    fitted = usable & (params["status"] == 0)
    alb_err = np.mean(np.abs(albedo - albedo_t) / albedo_t, axis=1)
    alb_bias = np.mean((albedo - albedo_t) / albedo_t, axis=1)
    rho_err = np.abs(params["rho_s"] - rho_t) / rho_t
    m_err = np.abs(params["m"] - m_t) / m_t
    nd = _unit(params["diffuse_normals"])
    ang = np.degrees(np.arccos(np.clip(np.sum(nd * normal_t, axis=1), -1.0, 1.0)))
    rows = []
    groups = [(int(k), name) for k, name in sorted(region_names.items())] + [(None, "all")]
    for label, name in groups:
        sel = np.ones(len(labels), bool) if label is None else labels == label
        u, f = sel & usable, sel & fitted
        row = {"region": name, "label": label, "vertices": int(sel.sum()), "usable": int(u.sum()),
               "fitted": int(f.sum()),
               "albedo_err": _median(alb_err[u]), "albedo_bias": _median(alb_bias[u]),
               "rho_s_err": _median(rho_err[f]), "m_err": _median(m_err[f]),
               "normal_deg": _median(ang[u]),
               "rho_s_true": _median(rho_t[sel]), "m_true": _median(m_t[sel])}
        st = np.median(sigma_t[sel], axis=0) if sel.any() else np.full(3, np.nan)
        row["sigma_tr_true"] = st.tolist()
        if sigma_tr_model is not None and sel.any():
            row["sigma_tr_err"] = float(np.max(np.abs(np.asarray(sigma_tr_model) - st) / st))
        else:
            row["sigma_tr_err"] = None
        enough = row["usable"] >= MIN_VERTICES
        row["judged"] = bool(enough)
        verdicts = {}
        if enough:
            verdicts["albedo"] = row["albedo_err"] is not None and row["albedo_err"] <= TOLERANCES["albedo"]
            verdicts["normal_deg"] = row["normal_deg"] is not None and row["normal_deg"] <= TOLERANCES["normal_deg"]
            if row["fitted"] >= MIN_VERTICES:
                verdicts["rho_s"] = row["rho_s_err"] <= TOLERANCES["rho_s"]
                verdicts["m"] = row["m_err"] <= TOLERANCES["m"]
            else:
                verdicts["rho_s"] = verdicts["m"] = None
        row["pass"] = verdicts
        if not enough:
            row["why_not_judged"] = (f"{row['usable']} usable vertices (< {MIN_VERTICES}): the region is "
                                     f"{'not on this head' if row['vertices'] == 0 else 'seen by too few cameras or lit too little'}")
        rows.append(row)
    return rows
