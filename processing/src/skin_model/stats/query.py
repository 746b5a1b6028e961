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

from dome_formats.subject import CONDITIONS, parse_gender, parse_skin_type, skin_type_text

__all__ = ["Query", "select", "summarise", "parse_group", "GroupIndex"]


@dataclass(frozen=True)
class Query:
    """A group of subjects; ``None`` means any."""

    gender: str | None = None
    age_min_years: float | None = None
    age_max_years: float | None = None
    skin_type: int | None = None
    condition: str | None = None

    def describe(self) -> str:
        """The group in words, e.g. ``gender F, age 20-40, skin type II`` (``everyone``)."""
        parts = []
        if self.gender is not None:
            parts.append(f"gender {self.gender}")
        lo, hi = self.age_min_years, self.age_max_years
        if lo is not None or hi is not None:
            parts.append("age " + (f"{lo:g}-{hi:g}" if lo is not None and hi is not None
                                   else f"{lo:g} or more" if lo is not None else f"up to {hi:g}"))
        if self.skin_type is not None:
            parts.append(f"skin type {skin_type_text(self.skin_type)}")
        if self.condition is not None:
            parts.append(f"condition {self.condition}")
        return ", ".join(parts) or "everyone"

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


_GROUP_KEYS = ("gender", "age", "skin_type", "condition")


def _age_range(text: str) -> tuple[float | None, float | None]:
    lo, sep, hi = text.partition("-")
    try:
        lo_v = float(lo) if lo.strip() else None
        hi_v = (float(hi) if hi.strip() else None) if sep else lo_v
    except ValueError:
        raise ValueError(f"age {text!r} is not a range of years such as 20-40, 20- or -40") from None
    if lo_v is None and hi_v is None:
        raise ValueError(f"age {text!r} gives neither end of a range")
    if lo_v is not None and hi_v is not None and lo_v > hi_v:
        raise ValueError(f"age {text!r} runs backwards")
    return lo_v, hi_v


def parse_group(text: str) -> Query:
    """A group from ``"gender=f,age=20-40,skin_type=II"`` (any of gender, age, skin_type, condition).

    Raises
    ------
    ValueError
        An unknown key, a key given twice, or a value that is not of the vocabulary (named).
    """
    given: dict = {}
    for part in filter(None, (p.strip() for p in str(text).split(","))):
        key, eq, value = part.partition("=")
        key = key.strip().lower().replace("-", "_")
        if not eq or not value.strip():
            raise ValueError(f"{part!r} is not key=value")
        if key not in _GROUP_KEYS:
            raise ValueError(f"{key!r} is not one of {', '.join(_GROUP_KEYS)}")
        if key in given:
            raise ValueError(f"{key} is given twice")
        given[key] = value.strip()
    if not given:
        raise ValueError("the group is empty: give e.g. gender=f,age=20-40,skin_type=II")
    lo, hi = _age_range(given["age"]) if "age" in given else (None, None)
    condition = given.get("condition")
    if condition is not None and condition.lower() not in CONDITIONS:
        raise ValueError(f"condition {condition!r} is not one of {', '.join(CONDITIONS)}")
    return Query(gender=parse_gender(given["gender"]) if "gender" in given else None,
                 age_min_years=lo, age_max_years=hi,
                 skin_type=parse_skin_type(given["skin_type"]) if "skin_type" in given else None,
                 condition=None if condition is None else condition.lower())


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


class GroupIndex:
    """The records laid out as arrays once, so that a group's :func:`summarise` is a masked mean.

    The browser answers many queries over one database: this is what it asks.
    ``GroupIndex(records).summarise(query)`` equals ``summarise(select(records, query))``
    to floating-point rounding.

    Raises
    ------
    ValueError
        Two records with different bin counts for one region's albedo histograms.
    """

    def __init__(self, records: list):
        self.records = list(records)
        n = len(self.records)
        self.regions = sorted({k for r in self.records for k in r.regions}, key=int)
        self.params = sorted({p for r in self.records for reg in r.regions.values() for p in reg})
        ri = {k: i for i, k in enumerate(self.regions)}
        pi = {k: i for i, k in enumerate(self.params)}
        self.medians = np.full((n, len(self.regions), len(self.params)), np.nan)
        self.has_region = np.zeros((n, len(self.regions)), bool)
        self.has_param = np.zeros((n, len(self.params)), bool)
        for s, r in enumerate(self.records):
            for reg, params in r.regions.items():
                self.has_region[s, ri[reg]] = True
                for p, v in params.items():
                    self.has_param[s, pi[p]] = True
                    self.medians[s, ri[reg], pi[p]] = v.get("median", np.nan)
        self.hist_regions = sorted({k for r in self.records for k in r.albedo_histograms}, key=int)
        self.hist_counts, self.hist_has, self.hist_edges = {}, {}, {}
        for reg in self.hist_regions:
            parts = [(s, r.albedo_histograms[reg]) for s, r in enumerate(self.records)
                     if reg in r.albedo_histograms]
            shape = np.shape(parts[0][1]["counts"])
            counts = np.zeros((n, *shape))
            for s, h in parts:
                c = np.asarray(h["counts"], np.float64)
                if c.shape != shape:
                    raise ValueError(f"region {reg}: albedo histograms of {shape} and {c.shape} bins")
                counts[s] = c
            self.hist_counts[reg] = counts
            self.hist_has[reg] = np.array([reg in r.albedo_histograms for r in self.records])
            self.hist_edges[reg] = [r.albedo_histograms[reg]["edges"] if reg in r.albedo_histograms
                                    else None for r in self.records]
        self.sigma = {}
        for name in ("sigma_a", "sigma_s_prime", "sigma_tr"):
            has = np.array([getattr(r, name) is not None for r in self.records], bool)
            vals = np.zeros((n, 3))
            for s, r in enumerate(self.records):
                if has[s]:
                    vals[s] = getattr(r, name)
            self.sigma[name] = (has, vals)

    def mask(self, query: Query) -> np.ndarray:
        return np.fromiter((query.admits(r) for r in self.records), bool, len(self.records))

    def summarise(self, query: Query) -> dict:
        """What ``summarise(select(records, query))`` gives."""
        m = self.mask(query)
        regions = [reg for i, reg in enumerate(self.regions) if self.has_region[m, i].any()]
        params = [p for i, p in enumerate(self.params) if self.has_param[m, i].any()]
        ri = {k: i for i, k in enumerate(self.regions)}
        pi = {k: i for i, k in enumerate(self.params)}
        vals = self.medians[m]
        finite = np.isfinite(vals)
        count = finite.sum(axis=0)
        x = np.where(finite, vals, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = x.sum(axis=0) / count
            var = np.where(finite, (vals - mean) ** 2, 0.0).sum(axis=0) / (count - 1)
            se = np.sqrt(var) / np.sqrt(count)

        def cell(i, j):
            k = int(count[i, j])
            if k == 0:
                return {"mean": None, "se": None, "n": 0}
            return {"mean": float(mean[i, j]), "se": float(se[i, j]) if k > 1 else None, "n": k}

        out_regions = {reg: {p: cell(ri[reg], pi[p]) for p in params} for reg in regions}
        hists = {}
        for reg in self.hist_regions:
            members = m & self.hist_has[reg]
            if not members.any():
                continue
            counts = self.hist_counts[reg][members].sum(axis=0)
            total = counts.sum(axis=1, keepdims=True)
            hists[reg] = {"edges": self.hist_edges[reg][int(np.argmax(members))],
                          "density": (counts / np.where(total > 0, total, 1)).tolist()}
        sigma = {}
        for name, (has, v) in self.sigma.items():
            chosen = m & has
            sigma[name] = v[chosen].mean(axis=0).tolist() if chosen.any() else None
        return {"n": int(m.sum()), "regions": out_regions, "albedo_histograms": hists,
                "sigma_per_mm": sigma}
