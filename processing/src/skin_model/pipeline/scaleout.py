"""Scale-out: mapping the vertex-chunk stage over a store, in process or on a Dask cluster.

The stage of :func:`skin_model.pipeline.stages.vertex_chunk_stage` depends
only on one chunk of the store, so a face is an embarrassingly parallel
map.  By default the map runs in this process, one chunk after another
(Dask's synchronous scheduler: the numba kernels already use every core, and
one chunk at a time bounds the memory); with ``scheduler="tcp://host:port"``
the chunks are submitted to that ``distributed`` scheduler and its workers
read the store themselves (the store path must be visible to them: a shared
file system, or the same machine).  Results come back in chunk order, so
the two give identical arrays.

References
----------
.. [Dask] Dask Development Team, "Dask: library for dynamic task
   scheduling", https://dask.org (``dask.delayed``, ``distributed.Client``).
"""

from __future__ import annotations

import time

from skin_model.errors import ProcessingError
from skin_model.pipeline.stages import merge_chunk_results, vertex_chunk_stage


def map_chunks(store, settings: dict | None = None, scheduler: str | None = None,
               progress=None, function=vertex_chunk_stage, connect_timeout_s: float = 20.0) -> dict:
    """Run ``function(store_path, start, stop, settings)`` on every chunk and merge the results.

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
        The chunk stage (picklable, module level).
    connect_timeout_s : float, default 20
        How long to try reaching the scheduler.

    Returns
    -------
    dict
        :func:`~skin_model.pipeline.stages.merge_chunk_results` of the
        chunks, with ``wall_s`` and ``scheduler`` added.
    """
    ranges = store.ranges()
    path = str(store.path)
    t0 = time.perf_counter()
    if scheduler is None:
        import dask

        results = []
        for k, (s, e) in enumerate(ranges):
            task = dask.delayed(function, pure=True)(path, s, e, settings)
            results.append(task.compute(scheduler="synchronous"))
            if progress:
                progress(k + 1, len(ranges))
    else:
        results = _distributed(function, path, ranges, settings, scheduler, progress, connect_timeout_s)
    merged = merge_chunk_results(results)
    merged["wall_s"] = time.perf_counter() - t0
    merged["scheduler"] = scheduler or "in-process"
    return merged


def _distributed(function, path, ranges, settings, address, progress, timeout_s):
    from distributed import Client, as_completed

    try:
        client = Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise ProcessingError(f"cannot reach the Dask scheduler at {address} ({exc}); start it with "
                              f"'dask scheduler' and workers with 'dask worker {address}', or run "
                              f"without --scheduler to process in this process") from exc
    try:
        futures = [client.submit(function, path, s, e, settings, pure=False) for s, e in ranges]
        done = 0
        for _ in as_completed(futures):
            done += 1
            if progress:
                progress(done, len(ranges))
        return client.gather(futures)
    finally:
        client.close()
