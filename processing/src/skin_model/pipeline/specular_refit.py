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
   (:func:`corrected_samples`; samples beyond ``arccos(MIN_COS)`` set aside);
2. Eq. 9's albedo on ``n_d``;
3. Eq. 10 on ``n_d``: ``f_s = f_r,d - alpha/pi Ft(w_i) Ft(w_o)``, grey;
4. Eq. 14 around ``n_d``, then the albedo refinement of
   :mod:`skin_model.albedo_refine` and the lobe again;
5. the per-view micro-normals (Sec. 5.1: the half-vector of each camera's
   brightest ``f_s``), accepted within ``micro_max_deg`` of ``n_d``.

When this pass follows, the first pass fits none of this (its setting
``first_pass_lobes`` is off): it only computes the photometric normals that
``n_d`` comes from, so a face pays for one albedo and lobe fit, not two.

Steps 2-5 are :func:`skin_model.pipeline.stages.lobe_stage`, the numba
kernels over the chunk's ragged samples (:mod:`skin_model.pipeline.chunks`),
parallel over lumitexels, with ``f_r,d`` and ``n_d`` in place of ``f_r``
and the mesh normal.  A mode with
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

from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.results import ChunkResult, ChunkTimings
from skin_model.pipeline.stages import DEFAULTS, lobe_stage

MIN_COS = 1e-3          # a sample at more than ~89.9 degrees to the corrected normal is set aside (NaN)


def write_pass_normals(path, diffuse: np.ndarray, chunk_vertices: int) -> str:
    """A Zarr group at ``path`` with the ``diffuse`` (V, 3) normals of the pass."""
    g = zarr.open_group(str(path), mode="w-")
    V = len(diffuse)
    cv = int(max(1, min(chunk_vertices, V)))
    g.create_array("diffuse", shape=(V, 3), chunks=(cv, 3), dtype="f8", fill_value=np.nan)[:] = diffuse
    return str(path)


@njit(parallel=True, cache=True, nogil=True)
def _corrected_kernel(offsets, n_mesh, n_d, fr, wi, min_cos, fr_d, n_s, counts):
    for v in prange(offsets.shape[0] - 1):
        k = 0
        for j in range(offsets[v], offsets[v + 1]):
            for a in range(3):
                n_s[j, a] = n_d[v, a]
            cos_d = n_d[v, 0] * wi[j, 0] + n_d[v, 1] * wi[j, 1] + n_d[v, 2] * wi[j, 2]
            if not cos_d > min_cos:
                for c in range(fr.shape[1]):
                    fr_d[j, c] = np.nan                # skipped by every kernel of the pass
                continue
            ratio = (n_mesh[v, 0] * wi[j, 0] + n_mesh[v, 1] * wi[j, 1] + n_mesh[v, 2] * wi[j, 2]) / cos_d
            for c in range(fr.shape[1]):
                fr_d[j, c] = fr[j, c] * ratio          # L / E_0 = f_r cos(n_mesh, wi); / cos(n_d, wi)
            k += 1
        counts[v] = k


def corrected_samples(offsets, fr, wi, n_mesh, n_d, out=None):
    """Eq. 8 again on the corrected normals, in the ragged layout (module docstring, step 1).

    One numba pass, parallel over lumitexels.  The samples keep their places
    (so the chunk's directions and cameras stay valid): one at more than
    ``arccos(MIN_COS)`` to ``n_d`` becomes NaN, which every kernel of the pass skips.

    Parameters
    ----------
    offsets : ndarray of shape (n + 1,) int64
    fr, wi : ndarray of shape (S, 3)
        Eq. 8's samples on the mesh normal and their light directions.
    n_mesh, n_d : ndarray of shape (n, 3)
        Each lumitexel's mesh and corrected normal.
    out : ndarray of shape (S, 3), optional
        Where to write ``fr_d`` (``fr`` itself is allowed).

    Returns
    -------
    fr_d : ndarray of shape (S, 3)
    n_s : ndarray of shape (S, 3), ``n_d`` per sample
    counts : ndarray of shape (n,) int64, the samples kept per lumitexel
    """
    offsets = np.ascontiguousarray(offsets, np.int64)
    fr = np.ascontiguousarray(fr, np.float64)
    fr_d = np.empty_like(fr) if out is None else out
    if fr_d.shape != fr.shape or fr_d.dtype != np.float64 or not fr_d.flags.c_contiguous:
        raise ValueError(f"out must be a C-contiguous float64 array of fr's shape {fr.shape}")
    n_s = np.empty((len(fr), 3))
    counts = np.empty(len(offsets) - 1, np.int64)
    _corrected_kernel(offsets, np.ascontiguousarray(n_mesh, np.float64), np.ascontiguousarray(n_d, np.float64),
                      fr, np.ascontiguousarray(wi, np.float64), MIN_COS, fr_d, n_s, counts)
    return fr_d, n_s, counts


def refit_chunk_stage(store_path: str, start: int, stop: int, settings: dict, lumitexels=None) -> ChunkResult:
    """Albedo, lobes and micro-normals of vertices ``start:stop`` on the pass normals (module docstring,
    steps 1-4).

    Parameters
    ----------
    store_path : str
        A :class:`~skin_model.pipeline.chunks.LumitexelStore`.
    start, stop : int
    settings : dict
        :data:`skin_model.pipeline.stages.DEFAULTS` overrides, plus
        ``normals_path`` (from :func:`write_pass_normals`).
    lumitexels : RaggedLumitexels, optional
        The chunk's lumitexels, already read (:func:`skin_model.pipeline.scaleout.map_chunks` reads them);
        their ``fr`` is overwritten with the corrected samples.

    Returns
    -------
    ChunkResult
        ``samples``, ``usable`` (n,) and :func:`~skin_model.pipeline.stages.lobe_stage`'s ``lobes``
        (no ``photometric``: the pass does not repeat it).
    """
    cfg = {**DEFAULTS, **settings}
    t0 = time.perf_counter()
    store = LumitexelStore(store_path)
    lt = store.read(start, stop) if lumitexels is None else lumitexels
    n_d = np.asarray(zarr.open_group(str(cfg["normals_path"]), mode="r")["diffuse"][start:stop], float)
    n_d = np.ascontiguousarray(np.where(np.isfinite(n_d[:, :1]), n_d, lt.normals))
    t_read = time.perf_counter() - t0
    t = time.perf_counter()
    fr_d, n_s, counts = corrected_samples(lt.offsets, lt.fr, lt.wi, lt.normals, n_d, out=lt.fr)
    t_corrected = time.perf_counter() - t
    usable = counts >= cfg["min_samples"]
    lobes, timings = lobe_stage(lt.offsets, counts, n_s, n_d, lt.wi, lt.wo, lt.camera, len(store.cameras), fr_d,
                                usable, start, cfg)
    timings = timings + ChunkTimings(read_s=t_read, albedo_s=t_corrected)
    return ChunkResult(counts.astype(np.int32), usable, lobes=lobes, timings=timings)


def refit_specular(store, folder, diffuse: np.ndarray, settings: dict, scheduler: str | None = None,
                   name: str = "pass_normals.zarr") -> ChunkResult:
    """Run :func:`refit_chunk_stage` over every chunk of ``store``; the pass normals go to ``folder/name``.

    Returns
    -------
    ChunkResult
        The merged chunk results (as :func:`skin_model.pipeline.scaleout.map_chunks`).
    """
    from skin_model.pipeline.scaleout import map_chunks

    path = Path(folder) / name
    write_pass_normals(path, diffuse, store.chunk_vertices)
    return map_chunks(store, {**settings, "normals_path": str(path)}, scheduler=scheduler,
                      function=refit_chunk_stage)
