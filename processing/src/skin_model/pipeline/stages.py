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

Every stage is a numba kernel over the chunk's ragged samples (only the
samples that exist, :mod:`skin_model.pipeline.chunks`), parallel over
lumitexels; the albedo, Eq. 10 and the fits take a normal per *sample*
(here the mesh normal repeated; per-view micro-normals for a refit).

The function takes only picklable arguments (a store path, a range, a
settings dict) and returns a :class:`~skin_model.pipeline.results.ChunkResult`
(dataclasses of arrays), so the same code runs in process or on Dask workers
(:mod:`skin_model.pipeline.scaleout`).

References
----------
.. [Weyrich 2006] T. Weyrich et al., ACM TOG 25(3), 2006, Secs. 5.1-5.3.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit, prange

from skin_model.albedo import diffuse_albedo_ragged
from skin_model.albedo_refine import refine_albedo_ragged
from skin_model.brdf.fresnel import ETA_SKIN
from skin_model.fit import FitStatus, fit_brdf_ragged
from skin_model.fit.brdf_fit import lobe_terms
from skin_model.normals.micro import micro_normals_ragged
from skin_model.normals.photometric import photometric_normals_ragged
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.results import ChunkResult, ChunkTimings, LobeFits, LobePass, Photometric, SamplePool
from skin_model.sample_geometry import SampleGeometry, sample_geometry

# Stage settings and their defaults; process_session and the paper-scale bench override them.
DEFAULTS = {
    "eta": ETA_SKIN,
    "min_samples": 8,             # fewer and a lumitexel's albedo minimum is not "stable"
    "albedo_discard_fraction": 0.01,
    "k_discard": None,            # set by the driver from the face's median sample count
    "uniform_stride": 1,          # every stride-th vertex enters the uniform fits' sample pool
    "micro_max_deg": 35.0,
    "albedo_refine_iterations": 1,  # 0: Eq. 9 exactly; 1: subtract the fitted lobe once (albedo_refine)
    "brdf_grid": 8,               # coarse-grid nodes of each lobe fit (fit_brdf's n_grid)
    "photometric_rounds": 3,      # photometric stereo fits per camera, each with Ft and cones at the last
                                  # estimate (photometric_normals's n_outer)
    "blinn_phong": True,          # also fit Blinn-Phong per lumitexel (for the per-region model choice)
    # albedo, lobes and micro-normals in this (first) pass; off when the specular pass on the corrected
    # normals follows (face_stage), which fits all three again on better normals: the first pass then
    # computes only what that pass needs from it, the photometric normals
    "first_pass_lobes": True,
}


@njit(parallel=True, cache=True, nogil=True)
def specular_kernel(offsets, ft_prod, fr, albedo, out):
    """Eq. 10 then grey, per ragged sample: ``out[j] = mean_c(fr[j, c] - albedo[v, c] / pi Ft Ft)``.

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,) int64
    ft_prod : ndarray of shape (S,), ``Ft(w_i) Ft(w_o)`` at each sample's normal
    fr : ndarray of shape (S, C)
    albedo : ndarray of shape (V, C)
    out : ndarray of shape (S,), written
    """
    V = offsets.shape[0] - 1
    C = fr.shape[1]
    for v in prange(V):
        for j in range(offsets[v], offsets[v + 1]):
            ft = ft_prod[j] / math.pi
            acc = 0.0
            for c in range(C):
                acc += fr[j, c] - albedo[v, c] * ft                         # Weyrich 2006, Eq. 10
            out[j] = acc / C


def specular_grey(offsets, n, wi, wo, fr, albedo: np.ndarray, eta: float = ETA_SKIN,
                  geometry: SampleGeometry | None = None) -> np.ndarray:
    """Eq. 10 then grey: f_s = f_r - alpha/pi Ft(wi) Ft(wo), averaged over colour channels.

    Highlights on skin are the colour of the light (white here), so the grey
    average of the three channels' residuals is the specular sample with
    a third of the noise variance (Weyrich 2006, Sec. 5.3).

    Parameters
    ----------
    offsets : ndarray of shape (V + 1,)
        Lumitexel ``v``'s samples are ``offsets[v]:offsets[v + 1]``.
    n : ndarray of shape (S, 3)
        Normal per sample (the lumitexel's, or a per-view micro-normal).
    wi, wo : ndarray of shape (S, 3)
    fr : ndarray of shape (S, C)
    albedo : ndarray of shape (V, C)
    geometry : SampleGeometry, optional
        The samples' :func:`~skin_model.sample_geometry.sample_geometry` at ``eta``, if the pass has it
        (``n``, ``wi``, ``wo`` are then not read).

    Returns
    -------
    ndarray of shape (S,), NaN where ``fr`` or ``albedo`` is.
    """
    geo = geometry if geometry is not None else sample_geometry(n, wi, wo, eta)
    if geo.eta != float(eta) or len(geo) != len(fr):
        raise ValueError(f"the geometry is of {len(geo)} samples at eta {geo.eta}, not {len(fr)} at {eta}")
    out = np.empty(len(fr))
    specular_kernel(np.ascontiguousarray(offsets, np.int64), geo.ft, np.ascontiguousarray(fr, np.float64),
                    np.ascontiguousarray(albedo, np.float64), out)
    return out


def blinn_phong_fit(off, n_s, wi, wo, fs, usable: np.ndarray, cfg: dict) -> LobeFits:
    """Eq. 14 with the Blinn-Phong lobe at the ``usable`` lumitexels, or, with ``cfg["blinn_phong"]`` off,
    a fit declined for every lumitexel (NaN, status -1 as for an unusable lumitexel): the per-region
    choice then has Torrance-Sparrow alone."""
    if not cfg["blinn_phong"]:
        return LobeFits.declined(len(off) - 1)
    return LobeFits.of(fit_brdf_ragged(off, n_s, wi, wo, fs, model="blinn_phong", eta=cfg["eta"],
                                       n_grid=int(cfg["brdf_grid"])), usable)


def vertex_chunk_stage(store_path: str, start: int, stop: int, settings: dict | None = None,
                       lumitexels=None) -> ChunkResult:
    """Run the per-lumitexel stages on vertices ``start:stop`` of a store.

    Parameters
    ----------
    store_path : str
        Path of a :class:`~skin_model.pipeline.chunks.LumitexelStore`.
    start, stop : int
        Vertex range (usually one chunk).
    settings : dict, optional
        Overrides of :data:`DEFAULTS`.
    lumitexels : RaggedLumitexels, optional
        The chunk's lumitexels, already read (:func:`skin_model.pipeline.scaleout.map_chunks` reads them).

    Returns
    -------
    ChunkResult
        Per vertex (n = stop - start): ``samples``, ``usable`` and the :class:`Photometric` normals per
        camera; with ``first_pass_lobes`` (the default) also :func:`lobe_stage`'s :class:`LobePass`
        (else ``lobes`` is None).
    """
    cfg = {**DEFAULTS, **(settings or {})}
    eta = cfg["eta"]
    t0 = time.perf_counter()
    store = LumitexelStore(store_path)
    lt = store.read(start, stop) if lumitexels is None else lumitexels
    t_read = time.perf_counter() - t0
    counts = lt.counts
    usable = counts >= cfg["min_samples"]
    t = time.perf_counter()
    C = len(store.cameras)
    ps = photometric_normals_ragged(lt.offsets, lt.camera, C, lt.normals, lt.wi, lt.wo, lt.fr, eta=eta,
                                    n_outer=int(cfg["photometric_rounds"]))
    out = ChunkResult(counts.astype(np.int32), usable, Photometric(ps.normals, ps.view, ps.albedo, ps.rms))
    timings = ChunkTimings(read_s=t_read, normals_s=time.perf_counter() - t)
    if cfg["first_pass_lobes"]:
        out.lobes, lobe_timings = lobe_stage(lt.offsets, counts, lt.sample_normals(), lt.normals, lt.wi, lt.wo,
                                             lt.camera, C, lt.fr, usable, start, cfg)
        timings = timings + lobe_timings
    out.timings = timings
    return out


def lobe_stage(off, counts, n_s, n_v, wi, wo, camera, n_cameras: int, fr, usable, start: int,
               cfg: dict) -> tuple[LobePass, ChunkTimings]:
    """Albedo (Eq. 9, refined), the Torrance-Sparrow and Blinn-Phong lobes (Eq. 14), the per-view
    micro-normals and the uniform fits' pool of one chunk's ragged samples, on the normals ``n_s`` (S, 3)
    per sample (``n_v`` (n, 3) per lumitexel, the micro-normals' diffuse normal); ``counts`` (n,) are the
    usable samples per lumitexel (a sample whose ``fr`` is NaN is skipped by every kernel).

    Both passes run it: the first on the mesh normal, the specular pass on the corrected normal and
    its corrected samples (:mod:`skin_model.pipeline.specular_refit`).

    Returns
    -------
    LobePass
        ``albedo`` (n, 3), ``ts`` and ``bp`` :class:`LobeFits`, ``micro``/``micro_hit`` (n, C, 3)/(n, C)
        and the uniform fits' :class:`SamplePool`.
    ChunkTimings
        Of the albedo, the lobes and the micro-normals.
    """
    eta = cfg["eta"]
    V = len(off) - 1
    t = time.perf_counter()
    geo = sample_geometry(n_s, wi, wo, eta)                        # shared by every kernel below
    k_discard = cfg["k_discard"]
    if k_discard is None:
        k_discard = max(1, int(cfg["albedo_discard_fraction"] * np.median(counts[usable]))) if usable.any() else 1
    albedo = diffuse_albedo_ragged(off, n_s, wi, wo, fr, eta=eta, k_discard=int(k_discard), geometry=geo)  # Eq. 9
    albedo[~usable] = np.nan
    t_albedo = time.perf_counter() - t
    t = time.perf_counter()
    iterations = int(cfg["albedo_refine_iterations"])
    terms = lobe_terms(n_s, wi, wo, "torrance_sparrow", eta, geometry=geo)
    for it in range(1 + iterations):
        fs = specular_grey(off, n_s, wi, wo, fr, np.where(usable[:, None], albedo, 0.0), eta, geometry=geo)  # Eq. 10
        ts = fit_brdf_ragged(off, n_s, wi, wo, fs, model="torrance_sparrow", eta=eta,
                             n_grid=int(cfg["brdf_grid"]), terms=terms)                             # Eq. 14
        if it == iterations:
            break
        albedo = refine_albedo_ragged(off, n_s, wi, wo, fr, albedo, ts.rho_s, ts.shape_param,
                                      usable & (ts.status == FitStatus.FITTED), eta, geometry=geo)
    del geo, terms
    ts_fits = LobeFits.of(ts, usable)
    bp_fits = blinn_phong_fit(off, n_s, wi, wo, fs, usable, cfg)
    t_brdf = time.perf_counter() - t
    t = time.perf_counter()
    micro, hit = micro_normals_ragged(off, camera, n_cameras, wi, wo, fs, n_v, cfg["micro_max_deg"])
    t_micro = time.perf_counter() - t
    stride = max(1, int(cfg["uniform_stride"]))
    pick = usable & ((np.arange(start, start + V) % stride) == 0)
    vid = np.repeat(np.arange(V), np.diff(off))
    take = np.nonzero(pick[vid] & np.isfinite(fs))[0]
    pool = SamplePool((start + vid[take]).astype(np.int64), n_s[take], wi[take], wo[take], fs[take])
    return (LobePass(albedo, ts_fits, bp_fits, micro, hit, pool),
            ChunkTimings(albedo_s=t_albedo, brdf_s=t_brdf, normals_s=t_micro))
