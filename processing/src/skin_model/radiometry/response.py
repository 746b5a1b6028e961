"""The camera response: raw counts above black as a polynomial of linear counts, and its inverse.

A machine-vision sensor is close to linear, but not exactly: the raw count
above black ``y`` of a pixel that collected ``x`` linear counts is

    y(x) = sum_j b_j x^j ,   j = 1..J,  b_1 = 1

(``b_1 = 1`` defines the linear unit by the low-signal slope, as the EMVA
1288 linearity figure does).  The daily calibration fits ``b`` to a
flat-field exposure bracket (:mod:`dome_calibration.radiometry`); processing
inverts it into a lookup table from raw code to linear counts above black,
which is the ``response`` argument of :func:`skin_model.hdr.merge_hdr`
(Debevec and Malik 1997 recover the same curve from an exposure series).

References
----------
.. [Debevec and Malik 1997] P. Debevec, J. Malik, "Recovering high dynamic
   range radiance maps from photographs", SIGGRAPH 1997.
.. [EMVA 1288] EMVA Standard 1288, release 3.1 (2016), linearity.
"""

from __future__ import annotations

import numpy as np

# the inverse is tabulated on this many linear values up to 1.2 x the usable range
INVERSE_NODES = 4096


def response_dn(x: np.ndarray, response_b: np.ndarray) -> np.ndarray:
    """Raw counts above black (same shape as ``x``) of linear counts ``x``: y = sum_j b_j x^j."""
    x = np.asarray(x, float)
    return sum(b * x ** (j + 1) for j, b in enumerate(np.asarray(response_b, float)))


def inverse_response_lut(response_b: np.ndarray, black_level_dn: float, usable_max_dn: float,
                         bit_depth: int) -> np.ndarray:
    """Linear counts above black for every raw code, the inverse of :func:`response_dn`.

    Parameters
    ----------
    response_b : ndarray of shape (J,)
        Polynomial coefficients, ``b_1 = 1``.
    black_level_dn : float
        Raw code of no light.
    usable_max_dn : float
        Raw code above which a pixel counts as saturated (the table still
        covers it, up to 1.2 times the usable range above black).
    bit_depth : int
        ADC bits: the table has ``2 ** bit_depth`` entries.

    Returns
    -------
    ndarray of shape (2 ** bit_depth,)
        Linear counts above black; codes below black map to ``code - black``
        (noise around zero stays unbiased), and only the monotone part of
        the polynomial is inverted.
    """
    dn = np.arange(1 << int(bit_depth), dtype=float) - float(black_level_dn)
    top = 1.2 * (float(usable_max_dn) - float(black_level_dn))
    x = np.linspace(0.0, top, INVERSE_NODES)
    y = response_dn(x, response_b)
    falls = np.nonzero(np.diff(y) <= 0)[0]
    n = falls[0] + 1 if len(falls) else len(x)
    return np.where(dn < 0, dn, np.interp(dn, y[:n], x[:n]))


def is_identity(response_b: np.ndarray) -> bool:
    """Whether the response is exactly linear (``b = (1, 0, ...)``)."""
    b = np.asarray(response_b, float)
    return b.size >= 1 and b[0] == 1.0 and not np.any(b[1:])
