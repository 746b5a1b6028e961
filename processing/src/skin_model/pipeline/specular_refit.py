"""The specular pass on the right normals: albedo and lobe refitted with the corrected normals.

The per-chunk stage (:mod:`skin_model.pipeline.stages`) has only the scan's
normal when it fits: Eq. 8 divided every sample by the irradiance of the
mesh normal, Eq. 9's albedo and Eq. 10's residual use it, and the lobe of
Eq. 14 is fitted around it.  Skin's micro-geometry tilts the true normal a
few degrees from the scan's, which a Torrance-Sparrow lobe of m ~ 0.3-0.5
cannot absorb: at paper scale with 1.5 degrees of micro-geometry the median
per-vertex rho_s error was 34 % and m 15 % (docs/performance.md).

As the paper does (Weyrich 2006, Sec. 5: the diffuse normals are photometric
normals corrected by the mesh, after Nehab 2005; the specular fit uses the
per-view micro-normals), this pass reads each chunk again and, per
lumitexel, with the corrected diffuse normal ``n_d`` and a specular normal
``n_s`` per sample:

1. undoes Eq. 8's mesh cosine: ``y = f_r cos(n_mesh, w_i)`` is the measured
   radiance over the LED's irradiance at normal incidence, and
   ``f_r,d = y / cos(n_d, w_i)`` is Eq. 8 on the corrected normal;
2. Eq. 9's albedo on ``n_d``;
3. Eq. 10 with the diffuse term on ``n_d`` and the specular sample on its
   own normal: ``f_s = (y - alpha/pi Ft Ft cos(n_d, w_i)) / cos(n_s, w_i)``;
4. Eq. 14 with the per-sample normals (:func:`skin_model.fit.fit_brdf`
   accepts them), then the albedo refinement of
   :mod:`skin_model.albedo_refine` and the lobe again, as the first pass.

``n_s`` is ``n_d`` (``mode="diffuse"``) or each view's micro-normal where
that view saw a highlight (``mode="micro"``, Sec. 5.1's half-way vectors).
What each buys is measured in docs/processing.md.  The normals travel to the
chunks in a small Zarr group beside the lumitexels (:func:`write_pass_normals`),
so the pass runs on Dask workers as the first does.

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Secs. 5.1-5.3, Eqs. 8-10, 14.
.. [Nehab 2005] D. Nehab et al., "Efficiently combining positions and
   normals for precise 3D geometry", SIGGRAPH 2005.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import zarr

from skin_model.albedo import diffuse_albedo
from skin_model.albedo_refine import refine_albedo
from skin_model.brdf.fresnel import fresnel_transmittance
from skin_model.fit import fit_brdf
from skin_model.pipeline.stages import DEFAULTS

MODES = ("diffuse", "micro")
MIN_COS = 1e-3          # a sample at more than ~89.9 degrees to the corrected normal is dropped


def write_pass_normals(path, diffuse: np.ndarray, micro: np.ndarray | None, chunk_vertices: int) -> str:
    """A Zarr group at ``path`` with ``diffuse`` (V, 3) and optionally ``micro`` (V, C, 3) normals."""
    g = zarr.open_group(str(path), mode="w-")
    V = len(diffuse)
    cv = int(max(1, min(chunk_vertices, V)))
    g.create_array("diffuse", shape=(V, 3), chunks=(cv, 3), dtype="f8", fill_value=np.nan)[:] = diffuse
    if micro is not None:
        g.create_array("micro", shape=micro.shape, chunks=(cv,) + micro.shape[1:], dtype="f4",
                       fill_value=np.nan)[:] = micro
    return str(path)


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _fields(prefix: str, fit, usable: np.ndarray, V: int) -> dict:
    out = {f"{prefix}_rho_s": np.full(V, np.nan), f"{prefix}_shape": np.full(V, np.nan),
           f"{prefix}_rms": np.full(V, np.nan), f"{prefix}_status": np.full(V, -1, np.int8),
           f"{prefix}_n": np.zeros(V, np.int32)}
    for key, val in (("rho_s", fit.rho_s), ("shape", fit.shape_param), ("rms", fit.rms),
                     ("status", fit.status), ("n", fit.n_samples)):
        out[f"{prefix}_{key}"][usable] = val
    return out


def refit_chunk_stage(store_path: str, start: int, stop: int, settings: dict) -> dict:
    """Albedo and lobes of vertices ``start:stop`` on the pass normals (module docstring, steps 1-4).

    Parameters
    ----------
    store_path : str
        A :class:`~skin_model.pipeline.chunks.LumitexelStore`.
    start, stop : int
    settings : dict
        :data:`skin_model.pipeline.stages.DEFAULTS` overrides, plus
        ``normals_path`` (from :func:`write_pass_normals`) and ``mode``.

    Returns
    -------
    dict of ndarray
        ``samples``, ``usable`` (n,), ``albedo`` (n, 3), the ``ts_*`` and
        ``bp_*`` fit fields (n,), the uniform-fit pool ``pool_vertex`` (P,),
        ``pool_n``/``pool_wi``/``pool_wo`` (P, 3), ``pool_fs`` (P,), and
        ``timings``.
    """
    from skin_model.pipeline.chunks import LumitexelStore

    cfg = {**DEFAULTS, **settings}
    eta, mode = cfg["eta"], cfg.get("mode", "diffuse")
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    t0 = time.perf_counter()
    store = LumitexelStore(store_path)
    lt = store.read(start, stop)
    g = zarr.open_group(str(cfg["normals_path"]), mode="r")
    n_mesh = lt.normals
    n_d = np.asarray(g["diffuse"][start:stop], float)
    n_d = np.where(np.isfinite(n_d[:, :1]), n_d, n_mesh)
    t_read = time.perf_counter() - t0
    t = time.perf_counter()
    V, K = lt.wi.shape[:2]
    cos_m = np.einsum("vj,vkj->vk", n_mesh, lt.wi)
    cos_d = np.einsum("vj,vkj->vk", n_d, lt.wi)
    y = lt.fr * cos_m[..., None]                                     # L / E_0: Eq. 8 without its cosine
    keep = cos_d > MIN_COS
    with np.errstate(invalid="ignore", divide="ignore"):
        fr_d = np.where(keep[..., None], y / cos_d[..., None], np.nan)       # Eq. 8 on n_d
    wi = np.where(np.isfinite(fr_d[..., :1]), lt.wi, np.nan)
    wo = np.where(np.isfinite(fr_d[..., :1]), lt.wo, np.nan)
    counts = np.sum(np.all(np.isfinite(fr_d), axis=-1), axis=1)
    usable = counts >= cfg["min_samples"]
    if mode == "micro" and "micro" in g:
        micro = np.asarray(g["micro"][start:stop], float)                    # (n, C, 3)
        cam_of_slot = np.repeat(np.arange(len(store.cameras)), len(store.leds))
        n_s = micro[:, cam_of_slot]
        n_s = np.where(np.isfinite(n_s[..., :1]), n_s, n_d[:, None, :])
    else:
        n_s = np.broadcast_to(n_d[:, None, :], (V, K, 3))
    cos_s = np.einsum("vkj,vkj->vk", n_s, wi)
    cos_o = np.einsum("vj,vkj->vk", n_d, wo)
    ft = fresnel_transmittance(np.clip(cos_d, 0, 1), eta) * fresnel_transmittance(np.clip(cos_o, 0, 1), eta)
    albedo = np.full((V, 3), np.nan)
    k_discard = cfg["k_discard"] or max(1, int(cfg["albedo_discard_fraction"] * np.median(counts[usable]))
                                        if usable.any() else 1)
    if usable.any():
        albedo[usable] = diffuse_albedo(n_d[usable], wi[usable], wo[usable], fr_d[usable], eta=eta,
                                        k_discard=int(k_discard))                 # Weyrich 2006, Eq. 9
    t_albedo = time.perf_counter() - t
    t = time.perf_counter()
    per_sample = mode == "micro"
    n_fit = n_s if per_sample else n_d
    iterations = int(cfg["albedo_refine_iterations"])
    for it in range(1 + iterations):
        a = np.where(usable[:, None], albedo, 0.0)
        diffuse_y = a[:, None, :] / np.pi * (ft * cos_d)[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):
            fs = np.mean(np.where((cos_s > MIN_COS)[..., None], (y - diffuse_y) / cos_s[..., None], np.nan),
                         axis=-1)                                                 # Weyrich 2006, Eq. 10
        fs = np.where(np.isfinite(wi[..., 0]), fs, np.nan)
        ts = fit_brdf(n_fit[usable], wi[usable], wo[usable], fs[usable], model="torrance_sparrow",
                      eta=eta)                                                    # Weyrich 2006, Eq. 14
        if it == iterations:
            break
        albedo[usable] = refine_albedo(n_d[usable], wi[usable], wo[usable], fr_d[usable], albedo[usable],
                                       ts.rho_s, ts.shape_param, ts.status == 0, eta)
    bp = fit_brdf(n_fit[usable], wi[usable], wo[usable], fs[usable], model="blinn_phong", eta=eta)
    out = {"samples": counts.astype(np.int32), "usable": usable, "albedo": albedo}
    out.update(_fields("ts", ts, usable, V))
    out.update(_fields("bp", bp, usable, V))
    t_brdf = time.perf_counter() - t
    stride = max(1, int(cfg["uniform_stride"]))
    pick = usable & ((np.arange(start, stop) % stride) == 0)
    rows, cols = np.nonzero(pick[:, None] & np.isfinite(fs))
    out.update({"pool_vertex": (start + rows).astype(np.int64), "pool_n": _unit(n_s[rows, cols]),
                "pool_wi": wi[rows, cols], "pool_wo": wo[rows, cols], "pool_fs": fs[rows, cols]})
    out["timings"] = {"read_s": t_read, "albedo_s": t_albedo, "brdf_s": t_brdf}
    return out


def refit_specular(store, folder, diffuse: np.ndarray, micro: np.ndarray | None, settings: dict,
                   mode: str = "diffuse", scheduler: str | None = None, name: str = "pass_normals.zarr") -> dict:
    """Run :func:`refit_chunk_stage` over every chunk of ``store``; the pass normals go to ``folder/name``.

    Returns
    -------
    dict
        The merged chunk results (as :func:`skin_model.pipeline.scaleout.map_chunks`).
    """
    from skin_model.pipeline.scaleout import map_chunks

    path = Path(folder) / name
    write_pass_normals(path, diffuse, micro if mode == "micro" else None, store.chunk_vertices)
    return map_chunks(store, {**settings, "normals_path": str(path), "mode": mode}, scheduler=scheduler,
                      function=refit_chunk_stage)
