"""Synthetic subjects drawn from the paper's population statistics.

Section 7 and Table 2: 149 subjects, 114 male / 35 female; skin types II-VI
(type I grouped with II) with (M/F) counts II 8/6, III 49/18, IV 40/8,
V 13/2, VI 4/1; ages (M/F) 20s or younger 61/18, 30s 37/10, 40s 10/2,
50s or older 6/5.  With ``n = 149`` the draw reproduces those counts exactly
(skin type and gender jointly, age given gender), shuffled; other ``n`` sample
the same proportions.

Translucency: per subject and site (forehead, cheek, neck) and channel,
sigma_tr is log-normal with Table 1's mean and variance, read literally as
printed.  Albedo depends on skin type (darker types absorb more, so with
sigma_tr fixed they get higher sigma_a and lower sigma_s', as in Figure 14).
Torrance-Sparrow parameters vary per region around
:data:`dome_sim.subjects.regions.REGION_TS`, with a skin-type trend (the
only reliable predictor in the paper's CCA), a small gender and age effect,
and, for men, rougher, more variable beard and mustache regions.

References
----------
Weyrich et al. 2006, Table 1, Table 2, Section 7, Figures 14-16.
Fitzpatrick 1988 (skin types).
"""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np

from dome_sim.subjects import regions
from dome_sim.subjects.face import SubjectParams

SKIN_TYPE_COUNTS_MF = {2: (8, 6), 3: (49, 18), 4: (40, 8), 5: (13, 2), 6: (4, 1)}     # Table 2
AGE_COUNTS_MF = {"<=20s": (61, 18), "30s": (37, 10), "40s": (10, 2), ">=50s": (6, 5)}  # Section 7
AGE_RANGES = {"<=20s": (18.0, 29.9), "30s": (30.0, 39.9), "40s": (40.0, 49.9), ">=50s": (50.0, 70.0)}
# Table 1: sigma_tr (1/mm) mean and variance, sites (forehead, cheek, neck) x channels (r, g, b)
SIGMA_TR_MEAN = np.array([[0.5443, 0.9831, 1.5499], [0.5572, 0.9751, 1.5494], [0.6911, 1.2488, 1.9159]])
SIGMA_TR_VAR = np.array([[0.0756, 0.1696, 0.2607], [0.1727, 0.2089, 0.1881], [0.2351, 0.3686, 0.4230]])
SITES = ("forehead", "cheek", "neck")
# mean diffuse albedo (r, g, b) per skin type: this simulator's choice, giving Figure 14's ranges
ALBEDO_BY_SKIN_TYPE = {2: (0.47, 0.35, 0.29), 3: (0.42, 0.30, 0.24), 4: (0.36, 0.24, 0.18),
                       5: (0.27, 0.17, 0.12), 6: (0.18, 0.11, 0.08)}
RHO_S_PER_SKIN_TYPE = 0.02          # rho_s shift per skin type step from III
M_PER_SKIN_TYPE = -0.008            # m shift per skin type step from III
M_PER_DECADE = 0.006                # rougher with age (finer wrinkles)
FEMALE_RHO_S = -0.02                # (small) gender effect on rho_s
BEARD_REGIONS = (1, 9, 10)


def _lognormal(rng: np.random.Generator, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Log-normal draws with the given mean and variance (elementwise)."""
    s2 = np.log1p(var / mean**2)
    return rng.lognormal(np.log(mean) - s2 / 2, np.sqrt(s2))


def _demographics(rng: np.random.Generator, n: int) -> list[tuple[int, str, str]]:
    """(skin type, gender, age bracket) per subject: exact Table 2 counts for n = 149."""
    pairs = [(t, g) for t, (m, f) in SKIN_TYPE_COUNTS_MF.items() for g, k in (("M", m), ("F", f))
             for _ in range(k)]
    ages = {g: [a for a, mf in AGE_COUNTS_MF.items() for _ in range(mf[i])] for i, g in enumerate("MF")}
    if n == len(pairs):
        order = rng.permutation(len(pairs))
        pairs = [pairs[i] for i in order]
        pools = {g: list(rng.permutation(ages[g])) for g in "MF"}
        return [(t, g, str(pools[g].pop())) for t, g in pairs]
    idx = rng.integers(0, len(pairs), n)
    return [(pairs[i][0], pairs[i][1], str(rng.choice(ages[pairs[i][1]]))) for i in idx]


def draw_subject(rng: np.random.Generator, subject_id: str, skin_type: int, gender: str,
                 age_years: float) -> SubjectParams:
    """One subject's parameters given its demographics."""
    albedo = np.asarray(ALBEDO_BY_SKIN_TYPE[skin_type]) * rng.normal(1.0, 0.06) * rng.normal(1.0, 0.03, 3)
    sigma_tr = _lognormal(rng, SIGMA_TR_MEAN, SIGMA_TR_VAR)
    shift = np.zeros((11, 2))
    shift[:, 0] += RHO_S_PER_SKIN_TYPE * (skin_type - 3) + (FEMALE_RHO_S if gender == "F" else 0.0)
    shift[:, 1] += M_PER_SKIN_TYPE * (skin_type - 3) + M_PER_DECADE * (age_years - 30.0) / 10.0
    ts = regions.draw_region_ts(rng, shift)
    if gender == "M":                          # facial hair: rougher, noisier in beard regions
        ts[list(BEARD_REGIONS), 1] += np.abs(rng.normal(0.04, 0.04, len(BEARD_REGIONS)))
    return SubjectParams(subject_id=subject_id, skin_type=skin_type, gender=gender,
                         age_years=round(float(age_years), 1),
                         albedo_rgb=tuple(float(x) for x in np.clip(albedo, 0.03, 0.9)),
                         sigma_tr_sites_per_mm=tuple(tuple(float(x) for x in row) for row in sigma_tr),
                         region_ts=tuple(tuple(float(x) for x in row) for row in ts),
                         feature_scale=float(np.clip(rng.normal(1.0, 0.1), 0.7, 1.3)),
                         axes_mm=tuple(float(a * rng.normal(1.0, 0.04)) for a in (74.0, 112.0, 96.0)),
                         n_freckles=int(rng.poisson(400 if skin_type <= 3 else 80)),
                         n_moles=int(rng.poisson(6)))


def draw_population(seed: int = 0, n: int = 149) -> list[SubjectParams]:
    """``n`` seeded subjects; with n = 149 the demographics match Table 2 and Section 7 exactly."""
    rng = np.random.default_rng([seed, 0x149])
    out = []
    for i, (skin_type, gender, bracket) in enumerate(_demographics(rng, n)):
        age = rng.uniform(*AGE_RANGES[bracket])
        out.append(draw_subject(rng, f"S{i:03d}", skin_type, gender, age))
    return out


def population_truth_json(subjects: list[SubjectParams], seed: int) -> dict:
    """The drawn population as JSON-able data, with the tables it was drawn from."""
    return {"seed": seed, "n": len(subjects), "sites": list(SITES),
            "source": {"skin_type_counts_mf": {str(k): v for k, v in SKIN_TYPE_COUNTS_MF.items()},
                       "age_counts_mf": AGE_COUNTS_MF, "sigma_tr_mean": SIGMA_TR_MEAN.tolist(),
                       "sigma_tr_var": SIGMA_TR_VAR.tolist(),
                       "albedo_by_skin_type": {str(k): v for k, v in ALBEDO_BY_SKIN_TYPE.items()}},
            "subjects": [asdict(s) for s in subjects]}


def save_population(path, subjects: list[SubjectParams], seed: int) -> None:
    """Write :func:`population_truth_json` to ``path``."""
    with open(path, "w") as fh:
        json.dump(population_truth_json(subjects, seed), fh, indent=2)
