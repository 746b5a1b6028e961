"""Order statistics in place, for numba kernels: the k-th smallest and the median without a sort or a copy.

``np.median`` inside a numba kernel copies its argument and is called once
per lumitexel (and camera, and IRLS round); the kernels that need a median
of a scratch buffer they own use :func:`median_inplace` instead, which gives
the same value (the mean of the two middle values for an even count).

References
----------
.. [Hoare 1961] C. A. R. Hoare, "Algorithm 65: Find", CACM 4(7), 1961.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def kth_smallest(a, n, k):
    """The ``k``-th smallest (0-based) of ``a[:n]``, by Hoare's selection; reorders ``a[:n]`` in place.

    Afterwards every ``a[i]``, ``i > k``, is at least the returned value.
    """
    lo, hi = 0, n - 1
    while lo < hi:
        pivot = a[(lo + hi) >> 1]
        i, j = lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i += 1
                j -= 1
        if k <= j:
            hi = j
        elif k >= i:
            lo = i
        else:
            return a[k]
    return a[k]


@njit(cache=True)
def median_inplace(a, n):
    """``np.median(a[:n])`` (the mean of the two middle values for even ``n``); reorders ``a[:n]``."""
    half = n >> 1
    if n & 1:
        return kth_smallest(a, n, half)
    lo = kth_smallest(a, n, half - 1)
    hi = a[half]
    for i in range(half + 1, n):
        hi = min(hi, a[i])
    return (lo + hi) / 2
