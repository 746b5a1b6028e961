"""In-place order statistics (skin_model.select) against NumPy's sort-based median and partition."""

import numpy as np
import pytest

from skin_model.select import kth_smallest, median_inplace


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7, 10, 33, 64, 501])
def test_median_and_kth_equal_numpy_with_ties(n):
    rng = np.random.default_rng(n)
    for values in (rng.normal(size=n), rng.integers(0, 4, n).astype(float)):   # continuous, and many ties
        a = np.concatenate([values, [np.inf] * 3])                              # only a[:n] is looked at
        assert median_inplace(a.copy(), n) == np.median(values)                 # same value exactly
        for k in {0, n // 2, n - 1}:
            b = a.copy()
            got = kth_smallest(b, n, k)
            assert got == np.sort(values)[k]
            assert np.all(b[k + 1:n] >= got) and np.array_equal(np.sort(b[:n]), np.sort(values))
