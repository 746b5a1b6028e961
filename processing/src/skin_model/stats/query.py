"""Averages over a group of subjects: what the paper's applet answered (Weyrich 2006, Sec. 7).

"An interactive applet that outputs average parameter values and histograms
based on user choice for gender, age, and skin type."  A :class:`Query` picks
subjects; :func:`summarise` gives the group's mean of each regional parameter
(the mean over subjects of their regional medians, with its standard error),
the pooled albedo histograms per region and the mean scattering coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Query", "select", "summarise"]


@dataclass(frozen=True)
class Query:
    """A group of subjects; ``None`` means any."""

    gender: str | None = None
    age_min_years: float | None = None
    age_max_years: float | None = None
    skin_type: int | None = None
    condition: str | None = None

    def admits(self, r) -> bool:
        if self.gender is not None and r.gender != self.gender:
            return False
        if self.skin_type is not None and r.skin_type != self.skin_type:
            return False
        if self.condition is not None and r.condition != self.condition:
            return False
        if self.age_min_years is not None and (r.age_years is None or r.age_years < self.age_min_years):
            return False
        if self.age_max_years is not None and (r.age_years is None or r.age_years > self.age_max_years):
            return False
        return True


def select(records: list, query: Query) -> list:
    """The records ``query`` admits."""
    return [r for r in records if query.admits(r)]


def _mean_se(values: list[float]) -> dict:
    v = np.asarray([x for x in values if np.isfinite(x)], np.float64)
    if v.size == 0:
        return {"mean": None, "se": None, "n": 0}
    se = float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else None
    return {"mean": float(v.mean()), "se": se, "n": int(v.size)}


def summarise(records: list) -> dict:
    """The group's averages (JSON types): ``n``, ``regions``, ``albedo_histograms``, ``sigma``."""
    regions = sorted({k for r in records for k in r.regions}, key=int)
    params = sorted({p for r in records for reg in r.regions.values() for p in reg})
    out_regions = {reg: {p: _mean_se([r.regions.get(reg, {}).get(p, {}).get("median", np.nan)
                                      for r in records]) for p in params} for reg in regions}
    hists = {}
    for reg in sorted({k for r in records for k in r.albedo_histograms}, key=int):
        parts = [r.albedo_histograms[reg] for r in records if reg in r.albedo_histograms]
        counts = np.sum([np.asarray(h["counts"], np.float64) for h in parts], axis=0)
        total = counts.sum(axis=1, keepdims=True)
        hists[reg] = {"edges": parts[0]["edges"],
                      "density": (counts / np.where(total > 0, total, 1)).tolist()}
    sigma = {}
    for name in ("sigma_a", "sigma_s_prime", "sigma_tr"):
        v = [getattr(r, name) for r in records if getattr(r, name) is not None]
        sigma[name] = np.mean(v, axis=0).tolist() if v else None
    return {"n": len(records), "regions": out_regions, "albedo_histograms": hists,
            "sigma_per_mm": sigma}
