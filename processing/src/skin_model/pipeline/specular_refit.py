"""The specular pass on the right normals: albedo and lobe refitted with the corrected normals.

The per-chunk stage (:mod:`skin_model.pipeline.stages`) has only the scan's
normal when it fits: Eq. 8 divided every sample by the irradiance of the
mesh normal, Eq. 9's albedo and Eq. 10's residual use it, and the lobe of
Eq. 14 is fitted around it.  Skin's micro-geometry tilts the true normal a
few degrees from the scan's, which a Torrance-Sparrow lobe of m ~ 0.3-0.5
cannot absorb: at paper scale with 1.5 degrees of micro-geometry the median
per-vertex rho_s error was 34 % and m 15 % (docs/performance.md).

As the paper does (Weyrich 2006, Sec. 5: the diffuse normals are photometric
normals corrected by the mesh, after Nehab 2005), this pass reads each chunk
again and, per lumitexel, with the corrected diffuse normal ``n_d``:

1. undoes Eq. 8's mesh cosine: ``y = f_r cos(n_mesh, w_i)`` is the measured
   radiance over the LED's irradiance at normal incidence, and
   ``f_r,d = y / cos(n_d, w_i)`` is Eq. 8 on the corrected normal
   (:func:`corrected_samples`; samples beyond ``arccos(MIN_COS)`` dropped);
2. Eq. 9's albedo on ``n_d``;
3. Eq. 10 on ``n_d``: ``f_s = f_r,d - alpha/pi Ft(w_i) Ft(w_o)``, grey;
4. Eq. 14 around ``n_d``, then the albedo refinement of
   :mod:`skin_model.albedo_refine` and the lobe again, as the first pass.

Every step is the first pass's numba kernel over the chunk's ragged samples
(:mod:`skin_model.pipeline.chunks`), parallel over lumitexels, with
``f_r,d`` and ``n_d`` in place of ``f_r`` and the mesh normal.  A mode with
the per-view micro-normals as the specular normals was measured much worse
on the synthetic face and dropped; what the pass buys, and that
measurement, are in docs/processing.md.  The normals travel to the chunks in
a small Zarr group beside the lumitexels (:func:`write_pass_normals`), so the
pass runs on Dask workers as the first does.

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
from numba import njit, prange

from skin_model.albedo import diffuse_albedo_ragged
from skin_model.albedo_refine import refine_albedo_ragged
from skin_model.fit import FitStatus, fit_brdf_ragged
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.stages import DEFAULTS, blinn_phong_fit, specular_grey

MIN_COS = 1e-3          # a sample at more than ~89.9 degrees to the corrected normal is dropped


def write_pass_normals(path, diffuse: np.ndarray, chunk_vertices: int) -> str:
    """A Zarr group at ``path`` with the ``diffuse`` (V, 3) normals of the pass."""
    g = zarr.open_group(str(path), mode="w-")
    V = len(diffuse)
    cv = int(max(1, min(chunk_vertices, V)))
    g.create_array("diffuse", shape=(V, 3), chunks=(cv, 3), dtype="f8", fill_value=np.nan)[:] = diffuse
    return str(path)


def _fields(prefix: str, fit, usable: np.ndarray, V: int) -> dict:
    out = {f"{prefix}_rho_s": np.full(V, np.nan), f"{prefix}_shape": np.full(V, np.nan),
           f"{prefix}_rms": np.full(V, np.nan), f"{prefix}_status": np.full(V, -1, np.int8),
           f"{prefix}_n": np.zeros(V, np.int32)}
    for key, val in (("rho_s", fit.rho_s), ("shape", fit.shape_param), ("rms", fit.rms),
                     ("status", fit.status), ("n", fit.n_samples)):
        out[f"{prefix}_{key}"][usable] = val[usable]
    return out


@njit(parallel=True, cache=True)
def _kept_counts(offsets, n_d, wi, min_cos, counts):
    for v in prange(offsets.shape[0] - 1):
        k = 0
        for j in range(offsets[v], offsets[v + 1]):
            if n_d[v, 0] * wi[j, 0] + n_d[v, 1] * wi[j, 1] + n_d[v, 2] * wi[j, 2] > min_cos:
                k += 1
        counts[v] = k


@njit(parallel=True, cache=True)
def _corrected_kernel(offsets, new_offsets, n_mesh, n_d, fr, wi, wo, min_cos, fr_d, wi_d, wo_d, n_s):
    for v in prange(offsets.shape[0] - 1):
        m = new_offsets[v]
        for j in range(offsets[v], offsets[v + 1]):
            cos_d = n_d[v, 0] * wi[j, 0] + n_d[v, 1] * wi[j, 1] + n_d[v, 2] * wi[j, 2]
            if not cos_d > min_cos:
                continue
            ratio = (n_mesh[v, 0] * wi[j, 0] + n_mesh[v, 1] * wi[j, 1] + n_mesh[v, 2] * wi[j, 2]) / cos_d
            for c in range(fr.shape[1]):
                fr_d[m, c] = fr[j, c] * ratio          # L / E_0 = f_r cos(n_mesh, wi); / cos(n_d, wi)
            for a in range(3):
                wi_d[m, a] = wi[j, a]
                wo_d[m, a] = wo[j, a]
                n_s[m, a] = n_d[v, a]
            m += 1


def corrected_samples(offsets, fr, wi, wo, n_mesh, n_d):
    """Eq. 8 again on the corrected normals, in the ragged layout (module docstring, step 1).

    One numba pass counts the kept samples per lumitexel, a second writes
    them, both parallel over lumitexels.

    Parameters
    ----------
    offsets : ndarray of shape (n + 1,) int64
    fr, wi, wo : ndarray of shape (S, 3)
        Eq. 8's samples on the mesh normal and their directions.
    n_mesh, n_d : ndarray of shape (n, 3)
        Each lumitexel's mesh and corrected normal.

    Returns
    -------
    offsets : ndarray of shape (n + 1,) int64
    fr_d, wi, wo, n_d : ndarray of shape (S', 3)
        Only the samples at less than ``arccos(MIN_COS)`` to ``n_d``; ``n_d`` per sample.
    """
    offsets = np.ascontiguousarray(offsets, np.int64)
    n_mesh = np.ascontiguousarray(n_mesh, np.float64)
    n_d = np.ascontiguousarray(n_d, np.float64)
    fr = np.ascontiguousarray(fr, np.float64)
    wi = np.ascontiguousarray(wi, np.float64)
    wo = np.ascontiguousarray(wo, np.float64)
    counts = np.empty(len(offsets) - 1, np.int64)
    _kept_counts(offsets, n_d, wi, MIN_COS, counts)
    off = np.zeros(len(offsets), np.int64)
    np.cumsum(counts, out=off[1:])
    S = int(off[-1])
    fr_d, wi_d, wo_d, n_s = np.empty((S, fr.shape[1])), np.empty((S, 3)), np.empty((S, 3)), np.empty((S, 3))
    _corrected_kernel(offsets, off, n_mesh, n_d, fr, wi, wo, MIN_COS, fr_d, wi_d, wo_d, n_s)
    return off, fr_d, wi_d, wo_d, n_s


def refit_chunk_stage(store_path: str, start: int, stop: int, settings: dict) -> dict:
    """Albedo and lobes of vertices ``start:stop`` on the pass normals (module docstring, steps 1-4).

    Parameters
    ----------
    store_path : str
        A :class:`~skin_model.pipeline.chunks.LumitexelStore`.
    start, stop : int
    settings : dict
        :data:`skin_model.pipeline.stages.DEFAULTS` overrides, plus
        ``normals_path`` (from :func:`write_pass_normals`).

    Returns
    -------
    dict of ndarray
        ``samples``, ``usable`` (n,), ``albedo`` (n, 3), the ``ts_*`` and
        ``bp_*`` fit fields (n,), the uniform-fit pool ``pool_vertex`` (P,),
        ``pool_n``/``pool_wi``/``pool_wo`` (P, 3), ``pool_fs`` (P,), and
        ``timings``.
    """
    cfg = {**DEFAULTS, **settings}
    eta = cfg["eta"]
    t0 = time.perf_counter()
    lt = LumitexelStore(store_path).read(start, stop)
    n_d = np.asarray(zarr.open_group(str(cfg["normals_path"]), mode="r")["diffuse"][start:stop], float)
    n_d = np.where(np.isfinite(n_d[:, :1]), n_d, lt.normals)
    t_read = time.perf_counter() - t0
    t = time.perf_counter()
    off, fr_d, wi, wo, n_s = corrected_samples(lt.offsets, lt.fr, lt.wi, lt.wo, lt.normals, n_d)
    V = stop - start
    counts = np.diff(off)
    usable = counts >= cfg["min_samples"]
    k_discard = cfg["k_discard"]
    if k_discard is None:
        k_discard = max(1, int(cfg["albedo_discard_fraction"] * np.median(counts[usable]))) if usable.any() else 1
    albedo = diffuse_albedo_ragged(off, n_s, wi, wo, fr_d, eta=eta, k_discard=int(k_discard))  # Eq. 9 on n_d
    albedo[~usable] = np.nan
    t_albedo = time.perf_counter() - t
    t = time.perf_counter()
    iterations = int(cfg["albedo_refine_iterations"])
    for it in range(1 + iterations):
        fs = specular_grey(off, n_s, wi, wo, fr_d, np.where(usable[:, None], albedo, 0.0), eta)   # Eq. 10
        ts = fit_brdf_ragged(off, n_s, wi, wo, fs, model="torrance_sparrow", eta=eta,
                             n_grid=int(cfg["brdf_grid"]))                                       # Eq. 14
        if it == iterations:
            break
        albedo = refine_albedo_ragged(off, n_s, wi, wo, fr_d, albedo, ts.rho_s, ts.shape_param,
                                      usable & (ts.status == FitStatus.FITTED), eta)
    bp = blinn_phong_fit(off, n_s, wi, wo, fs, cfg)                                             # Eq. 14
    out = {"samples": counts.astype(np.int32), "usable": usable, "albedo": albedo}
    out.update(_fields("ts", ts, usable, V))
    out.update(_fields("bp", bp, usable, V))
    t_brdf = time.perf_counter() - t
    stride = max(1, int(cfg["uniform_stride"]))
    pick = usable & ((np.arange(start, stop) % stride) == 0)
    vid = np.repeat(np.arange(V), counts)
    take = np.nonzero(pick[vid] & np.isfinite(fs))[0]
    out.update({"pool_vertex": (start + vid[take]).astype(np.int64), "pool_n": n_s[take],
                "pool_wi": wi[take], "pool_wo": wo[take], "pool_fs": fs[take]})
    out["timings"] = {"read_s": t_read, "albedo_s": t_albedo, "brdf_s": t_brdf}
    return out


def refit_specular(store, folder, diffuse: np.ndarray, settings: dict, scheduler: str | None = None,
                   name: str = "pass_normals.zarr") -> dict:
    """Run :func:`refit_chunk_stage` over every chunk of ``store``; the pass normals go to ``folder/name``.

    Returns
    -------
    dict
        The merged chunk results (as :func:`skin_model.pipeline.scaleout.map_chunks`).
    """
    from skin_model.pipeline.scaleout import map_chunks

    path = Path(folder) / name
    write_pass_normals(path, diffuse, store.chunk_vertices)
    return map_chunks(store, {**settings, "normals_path": str(path)}, scheduler=scheduler,
                      function=refit_chunk_stage)
