"""Population statistics of translucency (Weyrich 2006, Sec. 5.4, Table 1).

Table 1 gives, per measurement site (cheek, forehead, neck below the chin)
and colour channel, the mean and variance of sigma_tr (Eq. 15) over the
subjects. The paper's ``sigma_tr_avg = [0.5508, 0.9791, 1.5497]`` is "the
mean over all subjects of the measurements for the forehead and cheek,
ignoring the neck": here the pooled mean of every forehead and cheek
measurement. With one measurement per subject and site it equals the mean
of the two site means (Table 1: (0.5572 + 0.5443) / 2 = 0.5508).

Variance: the sample variance (``ddof=1``) by default; the paper does not
say which, so ``ddof`` is a parameter. A measurement whose fit failed
(non-finite sigma_tr) is left out of that channel and counted in
``n_missing``.

References
----------
.. [1] T. Weyrich et al., "Analysis of Human Faces using a
   Measurement-Based Skin Reflectance Model", SIGGRAPH 2006, Sec. 5.4,
   Eq. 15 and Table 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SiteRecord", "TranslucencyTable", "translucency_table", "sigma_tr_average",
           "SITES", "AVERAGE_SITES"]

SITES = ("cheek", "forehead", "neck")
AVERAGE_SITES = ("forehead", "cheek")
_ALIASES = {"chin": "neck", "below_chin": "neck"}


@dataclass(frozen=True)
class SiteRecord:
    """One fitted site of one subject.

    Attributes
    ----------
    subject : str
        Pseudonymous subject id.
    site : str
        "forehead", "cheek" or "neck" ("chin" is accepted for "neck").
    sigma_tr_mm : ndarray of shape (C,)
        Fitted sigma_tr per channel, mm^-1.
    """

    subject: str
    site: str
    sigma_tr_mm: np.ndarray


@dataclass(frozen=True)
class TranslucencyTable:
    """Table 1: per site, arrays of shape (C,).

    Attributes
    ----------
    mean, var : dict of str -> ndarray of shape (C,)
        Mean (mm^-1) and variance (mm^-2) of sigma_tr over subjects.
    n, n_missing : dict of str -> ndarray of int, shape (C,)
        Measurements used and left out (non-finite).
    ddof : int
    """

    mean: dict
    var: dict
    n: dict
    n_missing: dict
    ddof: int

    def markdown(self, channels=("red", "green", "blue")) -> str:
        """The table in the paper's layout, as Markdown."""
        sites = [s for s in SITES if s in self.mean]
        head = "| sigma_tr (mm^-1) | " + " | ".join(f"{s} mean | {s} var" for s in sites) + " |"
        rule = "|---" * (1 + 2 * len(sites)) + "|"
        rows = [head, rule]
        for c, name in enumerate(channels):
            cells = [f"{self.mean[s][c]:.4f} | {self.var[s][c]:.4f}" for s in sites]
            rows.append(f"| {name} | " + " | ".join(cells) + " |")
        return "\n".join(rows)


def _canonical(site: str) -> str:
    site = _ALIASES.get(site.lower(), site.lower())
    if site not in SITES:
        raise ValueError(f"unknown site {site!r}; expected one of {SITES} (or 'chin')")
    return site


def _values(records, sites) -> np.ndarray:
    vals = [np.asarray(r.sigma_tr_mm, dtype=np.float64) for r in records
            if _canonical(r.site) in sites]
    if not vals:
        raise ValueError(f"no measurements at sites {sites}")
    return np.stack(vals)


def translucency_table(records, ddof: int = 1) -> TranslucencyTable:
    """Mean and variance of sigma_tr per site and channel (Table 1).

    Parameters
    ----------
    records : iterable of SiteRecord
    ddof : int
        Delta degrees of freedom of the variance.

    Returns
    -------
    TranslucencyTable
        Sites without measurements are absent.
    """
    records = list(records)
    mean, var, n, missing = {}, {}, {}, {}
    for site in SITES:
        if not any(_canonical(r.site) == site for r in records):
            continue
        v = _values(records, (site,))
        ok = np.isfinite(v)
        cnt = ok.sum(0)
        m = np.where(ok, v, 0.0).sum(0) / np.maximum(cnt, 1)
        ss = np.where(ok, (v - m) ** 2, 0.0).sum(0)
        mean[site] = np.where(cnt > 0, m, np.nan)
        var[site] = np.where(cnt > ddof, ss / np.maximum(cnt - ddof, 1), np.nan)
        n[site], missing[site] = cnt, (~ok).sum(0)
    return TranslucencyTable(mean, var, n, missing, ddof)


def sigma_tr_average(records, sites=AVERAGE_SITES) -> np.ndarray:
    """sigma_tr_avg: pooled mean over the forehead and cheek measurements, (C,), mm^-1."""
    v = _values(list(records), tuple(_canonical(s) for s in sites))
    return np.nanmean(v, axis=0)
