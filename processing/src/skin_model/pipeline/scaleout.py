"""Scale-out: mapping the vertex-chunk stage over a store, in process or on a Dask cluster.

The stage of :func:`skin_model.pipeline.stages.vertex_chunk_stage` depends
only on one chunk of the store, so a face is an embarrassingly parallel
map.  By default the map runs in this process, one chunk after another (the
numba kernels already use every core, and one chunk at a time bounds the
memory), with the next chunk read while the current one computes; with ``scheduler="tcp://host:port"``
the chunks are submitted to that ``distributed`` scheduler and its workers
read the store themselves (the store path must be visible to them: a shared
file system, or the same machine).  Results come back in chunk order, so
the two give identical arrays.

References
----------
.. [Dask] Dask Development Team, "Dask: library for dynamic task
   scheduling", https://dask.org (``distributed.Client``).
"""

from __future__ import annotations

import time

from concurrent.futures import ThreadPoolExecutor

from skin_model.errors import ProcessingError
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.stages import ChunkMerge, vertex_chunk_stage


def map_chunks(store, settings: dict | None = None, scheduler: str | None = None,
               progress=None, function=vertex_chunk_stage, connect_timeout_s: float = 20.0) -> dict:
    """Run ``function(store_path, start, stop, settings)`` on every chunk and merge the results.

    In process the function is also given the chunk's lumitexels, read ahead
    (``lumitexels=``, a :class:`~skin_model.pipeline.chunks.RaggedLumitexels`).

    Parameters
    ----------
    store : LumitexelStore
    settings : dict, optional
        Passed to every chunk.
    scheduler : str, optional
        Address of a Dask ``distributed`` scheduler (``tcp://127.0.0.1:8786``);
        ``None`` runs in process.
    progress : callable, optional
        ``progress(done, total)`` after each chunk.
    function : callable
        The chunk stage (picklable, module level), taking ``lumitexels=None``.
    connect_timeout_s : float, default 20
        How long to try reaching the scheduler.

    Returns
    -------
    dict
        The chunks' results merged (:class:`~skin_model.pipeline.stages.ChunkMerge`),
        with ``wall_s`` and ``scheduler`` added.
    """
    ranges = store.ranges()
    path = str(store.path)
    t0 = time.perf_counter()
    merge = ChunkMerge(store.n_vertices)
    if scheduler is None:
        _in_process(function, path, ranges, settings, progress, merge)
    else:
        _distributed(function, path, ranges, settings, scheduler, progress, connect_timeout_s, merge)
    merged = merge.result()
    merged["wall_s"] = time.perf_counter() - t0
    merged["scheduler"] = scheduler or "in-process"
    return merged


def _read(path: str, start: int, stop: int):
    return LumitexelStore(path).read(start, stop)


def _in_process(function, path, ranges, settings, progress, merge: ChunkMerge) -> None:
    """The chunks one after another, each chunk's read overlapped with the previous chunk's kernels.

    The read (decompression, the float64 copy, the directions) is mostly
    single-threaded while the kernels use every core, so a reader thread
    fetches chunk ``k + 1`` while chunk ``k`` computes; the chunk function gets
    the lumitexels it would have read (``lumitexels=``), so the results are
    those of the chunk function alone.  ``read_s`` becomes the time the
    kernels waited for a read.  Two chunks' samples are in memory at once.
    """
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="chunk-read") as reader:
        ahead = reader.submit(_read, path, *ranges[0]) if ranges else None
        for k, (s, e) in enumerate(ranges):
            t = time.perf_counter()
            lt = ahead.result()
            waited = time.perf_counter() - t
            ahead = reader.submit(_read, path, *ranges[k + 1]) if k + 1 < len(ranges) else None
            res = function(path, s, e, settings, lumitexels=lt)
            del lt
            res["timings"]["read_s"] = waited
            merge.add(s, e, res)
            del res
            if progress:
                progress(k + 1, len(ranges))


def _distributed(function, path, ranges, settings, address, progress, timeout_s, merge: ChunkMerge) -> None:
    from distributed import Client, as_completed

    try:
        client = Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise ProcessingError(f"cannot reach the Dask scheduler at {address} ({exc}); start it with "
                              f"'dask scheduler' and workers with 'dask worker {address}', or run "
                              f"without --scheduler to process in this process") from exc
    try:
        futures = {client.submit(function, path, s, e, settings, pure=False): (s, e) for s, e in ranges}
        done = 0
        for future in as_completed(list(futures)):
            merge.add(*futures.pop(future), future.result())
            future.release()
            done += 1
            if progress:
                progress(done, len(ranges))
    finally:
        client.close()
