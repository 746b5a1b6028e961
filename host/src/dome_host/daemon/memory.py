"""The daemon's heap between captures: large buffers given back to the system, not kept in arenas.

A capture allocates frame-sized arrays (hundreds of KiB to MiB each) on the
capture thread, the cameras' threads and the writer.  glibc's allocator
raises its mmap threshold to the size of the largest block freed (up to
32 MiB), so after the first capture every such array came from a thread's
malloc arena instead of its own mapping; freed, it stayed in the arena, and
each capture's new threads spread the next capture's arrays over arenas
again.  The daemon's resident memory grew by about a capture's frames a
capture (419 -> 1,447 MiB over 15 captures, issue 25) although Python held
nothing of them (tracemalloc and the objects alive stayed flat).

:func:`fix_mmap_threshold` pins the threshold (which also stops it moving),
so frame-sized blocks are mapped and unmapped with their array;
:func:`give_back` (``malloc_trim``) returns what the arenas still hold free
after each capture.  Both do nothing where the C library is not glibc.

Before the trim, :func:`give_back` runs a full garbage collection: a
simulated rig's scene (its face textures and the renderer's shadow-map
cache, some 50 MiB at ``size_px=48``) sits in reference cycles, which only a
collection of the oldest generation frees, and Python runs one of those
rarely; the ``dome daemon serve`` process kept one or two dead rigs a capture
(+55 MiB in steps, the soak of issue 25) until it came.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc

M_MMAP_THRESHOLD = -3            # mallopt parameter (glibc malloc.h)
MMAP_THRESHOLD_BYTES = 256 * 1024


def _libc():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return None
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "malloc_trim") else None


def fix_mmap_threshold(threshold_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Blocks of ``threshold_bytes`` and more mapped on their own, for good; False where not glibc."""
    libc = _libc()
    return bool(libc is not None and libc.mallopt(M_MMAP_THRESHOLD, threshold_bytes))


def give_back() -> bool:
    """Free what cycles hold, and return every malloc arena's free memory; False where not glibc."""
    gc.collect()
    libc = _libc()
    return bool(libc is not None and libc.malloc_trim(0) is not None)
