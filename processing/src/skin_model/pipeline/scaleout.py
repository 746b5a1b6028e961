"""Scale-out: mapping the vertex-chunk stage over a store, in process or on a Dask cluster.

The stage of :func:`skin_model.pipeline.stages.vertex_chunk_stage` depends
only on one chunk of the store, so a face is an embarrassingly parallel
map.  By default the map runs in this process, one chunk per core at a time
(each on one thread: see :func:`_in_process`); with ``scheduler="tcp://host:port"``
the chunks are submitted to that ``distributed`` scheduler and its workers
read the store themselves (the store path must be visible to them: a shared
file system, or the same machine).  Each chunk's results go into the
face-sized arrays at the chunk's own rows (:class:`~skin_model.pipeline.results.ChunkMerge`),
in whatever order chunks finish, so the two give identical arrays.

References
----------
.. [Dask] Dask Development Team, "Dask: library for dynamic task
   scheduling", https://dask.org (``distributed.Client``).
"""

from __future__ import annotations

import itertools
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

import numba

from skin_model.errors import ProcessingError
from skin_model.pipeline.chunks import LumitexelStore
from skin_model.pipeline.results import ChunkMerge, ChunkResult
from skin_model.pipeline.stages import vertex_chunk_stage


def map_chunks(store, settings: dict | None = None, scheduler: str | None = None,
               progress=None, function=vertex_chunk_stage, connect_timeout_s: float = 20.0) -> ChunkResult:
    """Run ``function(store_path, start, stop, settings)`` on every chunk and merge the results.

    In process the function is given the chunk's lumitexels, read on its thread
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
    ChunkResult
        The chunks' results merged (:class:`~skin_model.pipeline.results.ChunkMerge`),
        with ``wall_s`` and ``scheduler`` set.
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
    merged.wall_s = time.perf_counter() - t0
    merged.scheduler = scheduler or "in-process"
    return merged


def _one_chunk(function, path: str, start: int, stop: int, settings):
    """Read and run one chunk on this thread alone (numba's kernels on one thread here)."""
    numba.set_num_threads(1)                      # thread-local: the other chunk has the other core
    t = time.perf_counter()
    lt = LumitexelStore(path).read(start, stop)
    read_s = time.perf_counter() - t
    res = function(path, start, stop, settings, lumitexels=lt)
    res.timings.read_s = read_s
    return res


def _in_process(function, path, ranges, settings, progress, merge: ChunkMerge) -> None:
    """As many chunks at once as numba has threads, each chunk on one thread.

    A chunk's stages are short kernels with NumPy and Python between them
    (and the read, mostly single-threaded); run one chunk at a time on all
    cores and every core waits at each kernel's end for the slowest, and
    idles through the serial parts.  One chunk per thread keeps every core
    busy to the end of the face (measured in docs/performance.md).  The
    kernels release the GIL, and each writes per-lumitexel results only, so
    the results do not depend on the schedule; ``merge`` takes them in any
    order.  At most ``threads`` chunks are in memory at once.
    """
    threads = max(1, min(numba.get_num_threads(), len(ranges)))
    done = 0
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="chunk") as pool:
        pending = {}
        queue = iter(ranges)
        for s, e in itertools.islice(queue, threads):
            pending[pool.submit(_one_chunk, function, path, s, e, settings)] = (s, e)
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                merge.add(*pending.pop(future), future.result())
                done += 1
                if progress:
                    progress(done, len(ranges))
                for s, e in itertools.islice(queue, 1):
                    pending[pool.submit(_one_chunk, function, path, s, e, settings)] = (s, e)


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
