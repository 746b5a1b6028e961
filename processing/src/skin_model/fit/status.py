"""The one status vocabulary of every fit in processing.

Every fit (the specular BRDF fits, per lumitexel; the subsurface profile
fit, per channel) returns an integer status array whose values are
:class:`FitStatus` members: 0 is a good fit, anything else says why the fit
was declined or should be distrusted (the paper interpolates "lumitexels
with a badly conditioned fit", Weyrich 2006, Sec. 5.3).  Numba kernels use
the members' integer values.
"""

from __future__ import annotations

import enum


class FitStatus(enum.IntEnum):
    """Why a lumitexel's fit was accepted or declined.

    FITTED
        Parameters are inside the bounds and explain the data.
    TOO_FEW_SAMPLES
        Fewer than ``min_samples`` samples with finite ``fs`` and both
        angles within ``max_angle_deg``; parameters are NaN.
    NO_HIGHLIGHT
        No specular signal: the best ``rho_s`` is 0 (``m`` / ``exponent`` NaN),
        or the lobe explains less than ``min_explained`` of the signal energy
        (parameters are reported but not trustworthy).
    ILL_CONDITIONED
        The optimum of a parameter lies on a bound, or ``rho_s`` is not
        finite: the data do not determine the model. Parameters are the
        best found, for inspection; interpolate them from neighbours.
    NOT_CONVERGED
        The solver did not converge (the subsurface profile fit).
    """

    FITTED = 0
    TOO_FEW_SAMPLES = 1
    NO_HIGHLIGHT = 2
    ILL_CONDITIONED = 3
    NOT_CONVERGED = 4
