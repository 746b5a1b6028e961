"""The per-vertex-chunk stage of ``dome process``: everything one lumitexel needs alone.

For one chunk of vertices of a :class:`~skin_model.pipeline.chunks.LumitexelStore`:

1. diffuse albedo, the stable minimum of Eq. 9 (Weyrich 2006, Sec. 5.2);
2. the grey specular residual of Eq. 10 (Sec. 5.3);
3. per-lumitexel Torrance-Sparrow (Eq. 12) and Blinn-Phong (Eq. 11) fits of
   Eq. 14;
4. photometric stereo per camera (Sec. 5.1, Barsky and Petrou 2001);
5. per-view micro-normals from the brightest specular sample (Sec. 5.1);
6. the pooled samples of a deterministic subsample of lumitexels (every
   ``stride``-th vertex) for the spatially uniform fits, flattened to
   one-sample pseudo-lumitexels.

The function takes only picklable arguments (a store path, a range, a
settings dict) and returns a dict of arrays, so the same code runs in
process or on Dask workers (:mod:`skin_model.pipeline.scaleout`).

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Secs. 5.1-5.3.
"""

from __future__ import annotations

import time

import numpy as np

from skin_model.albedo import diffuse_albedo
from skin_model.albedo_refine import refine_albedo
from skin_model.brdf.fresnel import ETA_SKIN, fresnel_transmittance
from skin_model.fit import FitStatus, fit_brdf
from skin_model.normals.micro import micro_normals
from skin_model.normals.photometric import photometric_normals

# Stage settings and their defaults; process_session and the paper-scale bench override them.
DEFAULTS = {
    "eta": ETA_SKIN,
    "min_samples": 8,             # fewer and a lumitexel's albedo minimum is not "stable"
    "albedo_discard_fraction": 0.01,
    "k_discard": None,            # set by the driver from the face's median sample count
    "uniform_stride": 1,          # every stride-th vertex enters the uniform fits' sample pool
    "micro_max_deg": 35.0,
    "albedo_refine_iterations": 1,  # 0: Eq. 9 exactly; 1: subtract the fitted lobe once (albedo_refine)
}


def specular_grey(normals, wi, wo, fr, albedo: np.ndarray, eta: float = ETA_SKIN) -> np.ndarray:
    """Eq. 10 then grey: f_s = f_r - alpha/pi Ft(wi) Ft(wo), averaged over colour channels.

    Highlights on skin are the colour of the light (white here), so the grey
    average of the three channels' residuals is the specular sample with
    a third of the noise variance (Weyrich 2006, Sec. 5.3).

    Parameters
    ----------
    normals : ndarray of shape (V, 3)
    wi, wo : ndarray of shape (V, K, 3)
    fr : ndarray of shape (V, K, C)
    albedo : ndarray of shape (V, C)

    Returns
    -------
    ndarray of shape (V, K), NaN where ``fr`` is.
    """
    n = normals[:, None, :]
    cos_i = np.sum(n * wi, axis=-1)
    cos_o = np.sum(n * wo, axis=-1)
    ft = fresnel_transmittance(cos_i, eta) * fresnel_transmittance(cos_o, eta)
    fs = fr - albedo[:, None, :] / np.pi * ft[..., None]                     # Weyrich 2006, Eq. 10
    return np.mean(fs, axis=-1)


def _fit_fields(prefix: str, fit, usable: np.ndarray, V: int) -> dict:
    out = {f"{prefix}_rho_s": np.full(V, np.nan), f"{prefix}_shape": np.full(V, np.nan),
           f"{prefix}_rms": np.full(V, np.nan), f"{prefix}_status": np.full(V, -1, np.int8),
           f"{prefix}_n": np.zeros(V, np.int32)}
    out[f"{prefix}_rho_s"][usable] = fit.rho_s
    out[f"{prefix}_shape"][usable] = fit.shape_param
    out[f"{prefix}_rms"][usable] = fit.rms
    out[f"{prefix}_status"][usable] = fit.status
    out[f"{prefix}_n"][usable] = fit.n_samples
    return out


def vertex_chunk_stage(store_path: str, start: int, stop: int, settings: dict | None = None) -> dict:
    """Run the per-lumitexel stages on vertices ``start:stop`` of a store.

    Parameters
    ----------
    store_path : str
        Path of a :class:`~skin_model.pipeline.chunks.LumitexelStore`.
    start, stop : int
        Vertex range (usually one chunk).
    settings : dict, optional
        Overrides of :data:`DEFAULTS`.

    Returns
    -------
    dict of ndarray
        Per vertex (n = stop - start): ``samples`` (n,), ``usable`` (n,),
        ``albedo`` (n, 3), ``ts_*`` and ``bp_*`` fit fields (n,),
        ``ps_normals``/``ps_view`` (n, C, 3), ``ps_albedo``/``ps_rms`` (n, C),
        ``micro``/``micro_hit`` (n, C, 3)/(n, C); the pooled uniform-fit
        samples ``pool_vertex`` (P,), ``pool_n``/``pool_wi``/``pool_wo`` (P, 3),
        ``pool_fs`` (P,); and ``timings`` {name: seconds}.
    """
    from skin_model.pipeline.chunks import LumitexelStore

    cfg = {**DEFAULTS, **(settings or {})}
    t0 = time.perf_counter()
    store = LumitexelStore(store_path)
    lt = store.read(start, stop)
    t_read = time.perf_counter() - t0
    V = stop - start
    counts = lt.samples_per_vertex
    usable = counts >= cfg["min_samples"]
    t = time.perf_counter()
    albedo = np.full((V, 3), np.nan)
    k_discard = cfg["k_discard"]
    if k_discard is None:
        k_discard = max(1, int(cfg["albedo_discard_fraction"] * np.median(counts[usable]))) if usable.any() else 1
    if usable.any():
        albedo[usable] = diffuse_albedo(lt.normals[usable], lt.wi[usable], lt.wo[usable], lt.fr[usable],
                                        eta=cfg["eta"], k_discard=int(k_discard))   # Weyrich 2006, Eq. 9
    t_albedo = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(1 + int(cfg["albedo_refine_iterations"])):
        fs = specular_grey(lt.normals, lt.wi, lt.wo, lt.fr, np.where(usable[:, None], albedo, 0.0), cfg["eta"])
        ts = fit_brdf(lt.normals[usable], lt.wi[usable], lt.wo[usable], fs[usable],
                      model="torrance_sparrow", eta=cfg["eta"])                 # Weyrich 2006, Eq. 14
        if _ == int(cfg["albedo_refine_iterations"]):
            break
        albedo[usable] = refine_albedo(lt.normals[usable], lt.wi[usable], lt.wo[usable], lt.fr[usable],
                                       albedo[usable], ts.rho_s, ts.shape_param, ts.status == FitStatus.FITTED, cfg["eta"])
    out = {"samples": counts.astype(np.int32), "usable": usable, "albedo": albedo}
    out.update(_fit_fields("ts", ts, usable, V))
    bp = fit_brdf(lt.normals[usable], lt.wi[usable], lt.wo[usable], fs[usable], model="blinn_phong",
                  eta=cfg["eta"])                                               # Weyrich 2006, Eq. 14
    out.update(_fit_fields("bp", bp, usable, V))
    t_brdf = time.perf_counter() - t
    t = time.perf_counter()
    ps = photometric_normals(lt.normals, lt.wi, lt.wo, lt.fr, store.cam_start, eta=cfg["eta"])
    micro, hit = micro_normals(lt.wi, lt.wo, fs, store.cam_start, lt.normals, cfg["micro_max_deg"])
    out.update({"ps_normals": ps.normals, "ps_view": ps.view, "ps_albedo": ps.albedo, "ps_rms": ps.rms,
                "micro": micro, "micro_hit": hit})
    t_normals = time.perf_counter() - t
    stride = max(1, int(cfg["uniform_stride"]))
    pick = usable & ((np.arange(start, stop) % stride) == 0)
    rows, cols = np.nonzero(pick[:, None] & np.isfinite(fs))
    out.update({"pool_vertex": (start + rows).astype(np.int64), "pool_n": lt.normals[rows],
                "pool_wi": lt.wi[rows, cols], "pool_wo": lt.wo[rows, cols], "pool_fs": fs[rows, cols]})
    out["timings"] = {"read_s": t_read, "albedo_s": t_albedo, "brdf_s": t_brdf, "normals_s": t_normals}
    return out


def merge_chunk_results(results: list[dict]) -> dict:
    """Concatenate the chunk results in vertex order; timings are summed."""
    merged = {}
    for key in results[0]:
        if key == "timings":
            merged[key] = {k: float(sum(r[key][k] for r in results)) for k in results[0][key]}
        else:
            merged[key] = np.concatenate([r[key] for r in results])
    return merged
