"""The paper's population tables: Table 1 (sigma_tr per site) and Table 2 (skin types).

Table 1 gives, per measurement site (cheek, forehead, neck below the chin)
and colour channel, the mean and variance of sigma_tr over the subjects;
sigma_tr_avg is the mean over subjects of forehead and cheek, ignoring the
neck (Sec. 5.4).  Table 2 counts the subjects per Fitzpatrick skin type and
gender, with type I grouped with II (Sec. 7).

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Tables 1 and 2, Secs. 5.4 and 7.
.. [2] T. B. Fitzpatrick, "The validity and practicality of sun-reactive skin
   types I through VI", Arch. Dermatol. 124, 1988.
"""

from __future__ import annotations

import numpy as np

__all__ = ["sigma_tr_table", "sigma_tr_average", "skin_type_table", "SKIN_TYPES"]

SKIN_TYPES = (2, 3, 4, 5, 6)        # Fitzpatrick II-VI; I is counted as II (Sec. 7)
AVERAGE_SITES = ("forehead", "cheek")


def sigma_tr_table(per_subject: list[dict]) -> dict:
    """Mean and (unbiased) variance of sigma_tr per site and channel.

    Parameters
    ----------
    per_subject : list of dict of site -> sequence of 3 floats (mm^-1)
        Sites a subject was not measured at are simply absent.

    Returns
    -------
    dict of site -> {"mean": [r, g, b], "var": [r, g, b], "n": int}
    """
    sites = sorted({s for d in per_subject for s in d})
    out = {}
    for site in sites:
        v = np.array([d[site] for d in per_subject if site in d], np.float64)
        out[site] = {"mean": v.mean(axis=0).tolist(),
                     "var": (v.var(axis=0, ddof=1) if len(v) > 1 else np.full(3, np.nan)).tolist(),
                     "n": int(len(v))}
    return out


def sigma_tr_average(per_subject: list[dict]) -> np.ndarray:
    """sigma_tr_avg: the mean over subjects of their forehead and cheek values (Sec. 5.4)."""
    v = [d[s] for d in per_subject for s in AVERAGE_SITES if s in d]
    if not v:
        raise ValueError("no forehead or cheek measurement to average")
    return np.mean(np.asarray(v, np.float64), axis=0)


def skin_type_table(subjects: list[dict]) -> dict:
    """Subjects per skin type and gender: {type: {"M": n, "F": n}} (type 1 counted as 2)."""
    table = {t: {"M": 0, "F": 0} for t in SKIN_TYPES}
    for s in subjects:
        t = max(int(s["skin_type"]), 2)
        if t not in table or s["gender"] not in ("M", "F"):
            raise ValueError(f"subject {s.get('subject')}: skin type {s['skin_type']!r} or gender "
                             f"{s['gender']!r} is not one of Fitzpatrick I-VI and M/F")
        table[t][s["gender"]] += 1
    return table
