"""A vectorisable ``exp(-z)`` for the sums of the specular fit.

Eq. 14's closed-form search spends almost all its time in ``exp`` over the
samples of a lumitexel. libm's ``exp`` is a call that LLVM cannot vectorise
(numba has no SVML here), so each sample costs ~5 ns. This kernel uses only
multiplies and adds, which LLVM turns into SIMD code when the calling loop is
compiled with :data:`FAST` (re-association for the reductions, FMA
contraction; NaN and infinity semantics are kept)::

    exp(-z) = (exp(-z / 128))^128,   z clamped to [0, Z_MAX]

with ``exp(-z/128)`` from its degree-12 Taylor polynomial on [-0.5, 0]
(truncation below ``0.5^13 / 13! = 2e-14``, times 128 by the squarings:
relative error below ``1e-11`` over the whole range). Arguments beyond
``Z_MAX = 64`` return ``exp(-64) = 1.6e-28`` instead of a smaller number;
the fit's callers shift exponents so the largest sample has ``z = 0``, so
such samples are ``1e-28`` of the peak and their contribution is nil.

References
----------
.. [Weyrich 2006] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", ACM TOG 25(3), 2006.
"""

from __future__ import annotations

from numba import njit

Z_MAX = 64.0
FAST = {"reassoc", "contract", "arcp"}

_C = (1.0, 1.0, 1.0 / 2, 1.0 / 6, 1.0 / 24, 1.0 / 120, 1.0 / 720, 1.0 / 5040,
      1.0 / 40320, 1.0 / 362880, 1.0 / 3628800, 1.0 / 39916800, 1.0 / 479001600)


@njit(cache=True, fastmath=FAST)
def exp_neg(z):
    """``exp(-z)`` for ``z >= 0`` to 1e-11 relative; ``z > 64`` gives ``exp(-64)``."""
    y = -min(max(z, 0.0), Z_MAX) * (1.0 / 128.0)
    p = _C[12]
    p = p * y + _C[11]
    p = p * y + _C[10]
    p = p * y + _C[9]
    p = p * y + _C[8]
    p = p * y + _C[7]
    p = p * y + _C[6]
    p = p * y + _C[5]
    p = p * y + _C[4]
    p = p * y + _C[3]
    p = p * y + _C[2]
    p = p * y + _C[1]
    p = p * y + _C[0]
    for _ in range(7):  # (exp(-z/128))^128
        p = p * p
    return p
