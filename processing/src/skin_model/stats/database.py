"""The face reflectance database: one record per processed subject, by face region.

Weyrich 2006, Sec. 7 ("Dissemination"): "We are releasing all reflectance
data, such as BRDF coefficients, absorption and scattering coefficients, and
albedo histograms, for each subject."  A :class:`SubjectRecord` holds, for one
pseudonymous subject: the demographics the study records (age, gender,
Fitzpatrick skin type) and the session's external condition; per face region
the median and spread of every BRDF parameter map, its 64-bin histogram (on
the map's own range there, which ``dome edit --toward-group`` interpolates)
and the albedo histograms; the face's sigma_a, sigma_s' and sigma_tr, and sigma_tr per fiber site.

On disk a database is a folder:

===================  ========================================================
``subjects.jsonl``   one record per line (the whole data, for programs)
``regions.csv``      subject, region, parameter, median, iqr, n (for people
                     and spreadsheets)
``subjects.csv``     subject, age, gender, skin type, condition, sigma values
``schema.json``      the format name and version
===================  ========================================================

References
----------
.. [1] T. Weyrich et al., SIGGRAPH 2006, Sec. 7.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from dome_formats.subject import CONDITIONS
from skin_model.edit.histograms import Histogram, histogram

__all__ = ["SubjectRecord", "record_from_face_model", "write_database", "read_database",
           "CONDITIONS", "DATABASE_SCHEMA"]

DATABASE_SCHEMA = "facedome.reflectance-database/1"
ALBEDO_BINS = 64
PARAMETER_BINS = 64         # per region and BRDF map, on the map's own range there
SAMPLES_PER_REGION = 500    # Sec. 7: "we randomly chose a few thousand vertices" per region


@dataclass
class SubjectRecord:
    """One subject of the database (see the module docstring)."""

    subject: str
    age_years: float | None
    gender: str | None
    skin_type: int | None
    condition: str = "normal"
    brdf_model: str = "torrance_sparrow"
    regions: dict = field(default_factory=dict)        # str(region) -> {param: {median, iqr, n}}
    samples: dict = field(default_factory=dict)        # str(region) -> [[rho_s, m], ...]
    albedo_histograms: dict = field(default_factory=dict)   # str(region) -> {edges, counts[3]}
    parameter_histograms: dict = field(default_factory=dict)  # str(region) -> {param: {range, counts}}
    sigma_a: list | None = None
    sigma_s_prime: list | None = None
    sigma_tr: list | None = None
    sigma_tr_sites: dict = field(default_factory=dict)  # site -> [r, g, b]

    def __post_init__(self):
        if self.condition not in CONDITIONS:
            raise ValueError(f"condition {self.condition!r} is not one of {', '.join(CONDITIONS)}")
        if self.gender not in (None, "M", "F"):
            raise ValueError(f"gender {self.gender!r} is not M or F")
        if self.skin_type is not None and not 1 <= int(self.skin_type) <= 6:
            raise ValueError(f"skin type {self.skin_type!r} is not Fitzpatrick I-VI (1-6)")

    def parameter(self, region, name: str) -> float:
        """The median of BRDF map ``name`` in ``region`` (NaN when absent)."""
        return float(self.regions.get(str(region), {}).get(name, {}).get("median", np.nan))

    def parameter_histogram(self, region, name: str) -> Histogram | None:
        """The histogram of BRDF map ``name`` in ``region`` (None when not recorded)."""
        h = self.parameter_histograms.get(str(region), {}).get(name)
        if h is None:
            return None
        lo, hi = h["range"]
        counts = np.asarray(h["counts"], np.float64)
        return Histogram(np.linspace(lo, hi, counts.size + 1), counts)


def _summary(v: np.ndarray) -> dict:
    q1, med, q3 = np.quantile(v, [0.25, 0.5, 0.75])
    return {"median": float(med), "iqr": float(q3 - q1), "n": int(v.size)}


def _lobe_samples(brdf: dict, inside: np.ndarray, rng) -> list | None:
    """Up to SAMPLES_PER_REGION (rho_s, m) pairs of random texels (rho_s: mean of channels)."""
    rho = [v for k, v in brdf.items() if k == "rho_s" or k.startswith("rho_s.")]
    if not rho or "m" not in brdf:
        return None
    pairs = np.stack([np.mean([r[inside] for r in rho], axis=0), brdf["m"][inside]], axis=1)
    pairs = pairs[np.isfinite(pairs).all(axis=1)]
    if len(pairs) > SAMPLES_PER_REGION:
        pairs = pairs[rng.choice(len(pairs), SAMPLES_PER_REGION, replace=False)]
    return pairs.astype(float).round(6).tolist()


def record_from_face_model(model, regions: np.ndarray | None, *, subject: str,
                           age_years=None, gender=None, skin_type=None, condition="normal",
                           sigma_tr_sites: dict | None = None) -> SubjectRecord:
    """A database record of a face model (``skin_model.model.FaceModel``).

    Parameters
    ----------
    model : FaceModel
    regions : ndarray of int, shape (H, W), optional
        Region label per texel (negative: none); without it the whole face is region 0.
    subject, age_years, gender, skin_type, condition
        From the catalog (pseudonymous) and the session.
    sigma_tr_sites : dict of site -> (3,) floats, optional
        The fiber measurements (mm^-1).
    """
    labels = (np.zeros(model.shape, np.int32) if regions is None
              else np.asarray(regions, np.int32))
    if labels.shape != tuple(model.shape):
        raise ValueError(f"a region map of {labels.shape} for maps of {tuple(model.shape)}")
    per_region, hists, samples, param_hists = {}, {}, {}, {}
    rng = np.random.default_rng(sum(map(ord, subject)))
    for r in sorted(int(v) for v in np.unique(labels[labels >= 0])):
        inside = labels == r
        params, shapes = {}, {}
        for name, m in model.brdf.items():
            v = m[inside]
            v = v[np.isfinite(v)]
            if v.size:
                params[name] = _summary(v)
                h = histogram(v, PARAMETER_BINS)
                shapes[name] = {"range": [float(h.edges[0]), float(h.edges[-1])],
                                "counts": h.counts.astype(int).tolist()}
        a = model.albedo[inside]
        a = a[np.isfinite(a).all(axis=1)]
        if not params and not a.size:
            continue
        per_region[str(r)] = params
        if shapes:
            param_hists[str(r)] = shapes
        pairs = _lobe_samples(model.brdf, inside, rng)
        if pairs is not None:
            samples[str(r)] = pairs
        if a.size:
            hists[str(r)] = {"edges": np.linspace(0.0, 1.0, ALBEDO_BINS + 1).tolist(),
                             "counts": [histogram(a[:, c], ALBEDO_BINS, (0.0, 1.0)).counts.tolist()
                                        for c in range(3)]}
    sub = model.subsurface
    return SubjectRecord(
        subject=subject, age_years=None if age_years is None else float(age_years),
        gender=gender, skin_type=None if skin_type is None else int(skin_type),
        condition=condition, brdf_model=model.brdf_model, regions=per_region, samples=samples,
        albedo_histograms=hists, parameter_histograms=param_hists,
        sigma_a=[float(v) for v in sub.sigma_a],
        sigma_s_prime=[float(v) for v in sub.sigma_s_prime],
        sigma_tr=[float(v) for v in sub.sigma_tr],
        sigma_tr_sites={k: [float(x) for x in v] for k, v in (sigma_tr_sites or {}).items()})


def write_database(folder, records: list[SubjectRecord]) -> Path:
    """Write a new database folder (never overwrites; written aside and renamed)."""
    folder = Path(folder)
    if folder.exists():
        raise FileExistsError(f"{folder} exists: a database is never overwritten")
    codes = [r.subject for r in records]
    if len(set(codes)) != len(codes):
        raise ValueError("a subject appears twice: one record per subject")
    tmp = folder.with_name(f".{folder.name}.partial-{os.getpid()}")
    tmp.mkdir(parents=True)
    try:
        with open(tmp / "schema.json", "w", encoding="utf-8") as f:
            json.dump({"schema": DATABASE_SCHEMA, "subjects": len(records)}, f)
        with open(tmp / "subjects.jsonl", "w", encoding="utf-8") as f:
            for r in records:
                f.write(json.dumps(asdict(r), allow_nan=True) + "\n")
        with open(tmp / "subjects.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["subject", "age_years", "gender", "skin_type", "condition", "brdf_model",
                        *(f"{q}_{c}_per_mm" for q in ("sigma_a", "sigma_s_prime", "sigma_tr")
                          for c in "rgb")])
            for r in records:
                w.writerow([r.subject, r.age_years, r.gender, r.skin_type, r.condition,
                            r.brdf_model, *(r.sigma_a or [None] * 3),
                            *(r.sigma_s_prime or [None] * 3), *(r.sigma_tr or [None] * 3)])
        with open(tmp / "regions.csv", "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(["subject", "region", "parameter", "median", "iqr", "n"])
            for r in records:
                for region, params in r.regions.items():
                    for name, s in params.items():
                        w.writerow([r.subject, region, name, s["median"], s["iqr"], s["n"]])
        os.rename(tmp, folder)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return folder


def read_database(folder) -> list[SubjectRecord]:
    """The records of a database folder.

    Raises
    ------
    ValueError
        Not a database of this format, or a damaged line (named).
    """
    folder = Path(folder)
    try:
        with open(folder / "schema.json", encoding="utf-8") as f:
            schema = json.load(f).get("schema")
    except (OSError, ValueError) as err:
        raise ValueError(f"{folder} is not a reflectance database ({err})") from err
    if schema != DATABASE_SCHEMA:
        raise ValueError(f"{folder}: schema {schema!r}, expected {DATABASE_SCHEMA!r}")
    out = []
    with open(folder / "subjects.jsonl", encoding="utf-8") as f:
        for i, line in enumerate(f, 1):
            try:
                out.append(SubjectRecord(**json.loads(line)))
            except (ValueError, TypeError) as err:
                raise ValueError(f"{folder}/subjects.jsonl line {i}: {err}") from err
    return out
