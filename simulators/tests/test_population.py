"""Population draws against the paper's statistics (Table 1, Table 2, Section 7)."""

from collections import Counter

import numpy as np
import pytest

from dome_sim.population import (AGE_COUNTS_MF, SIGMA_TR_MEAN, SIGMA_TR_VAR, SKIN_TYPE_COUNTS_MF,
                                 draw_population, population_truth_json)
from dome_sim.subjects.subsurface import scattering_from_albedo


def _bracket(age):
    return "<=20s" if age < 30 else "30s" if age < 40 else "40s" if age < 50 else ">=50s"


def test_149_subjects_match_table_2_and_the_age_distribution_exactly():
    pop = draw_population(seed=0)
    assert len(pop) == 149
    got = Counter((p.skin_type, p.gender) for p in pop)
    for t, (m, f) in SKIN_TYPE_COUNTS_MF.items():
        assert got[(t, "M")] == m and got[(t, "F")] == f
    ages = Counter((_bracket(p.age_years), p.gender) for p in pop)
    for b, (m, f) in AGE_COUNTS_MF.items():
        assert ages[(b, "M")] == m and ages[(b, "F")] == f
    assert sum(p.gender == "M" for p in pop) == 114


def test_sigma_tr_has_table_1_mean_and_variance():
    pop = draw_population(seed=1, n=3000)
    s = np.array([p.sigma_tr_sites_per_mm for p in pop])               # (n, site, channel)
    se = np.sqrt(SIGMA_TR_VAR / len(pop))
    assert np.all(np.abs(s.mean(axis=0) - SIGMA_TR_MEAN) < 4.5 * se)
    np.testing.assert_allclose(s.var(axis=0), SIGMA_TR_VAR, rtol=0.35)   # log-normal tails: var is noisy
    assert np.all(s > 0)


def test_darker_skin_has_lower_albedo_more_absorption_less_scattering():
    pop = draw_population(seed=2)
    by_type = {t: np.mean([p.albedo_rgb for p in pop if p.skin_type == t], axis=0) for t in range(2, 7)}
    means = np.array([by_type[t] for t in range(2, 7)])
    assert np.all(np.diff(means, axis=0) < 0)
    sa2, ss2 = scattering_from_albedo(by_type[2], 1.0)
    sa6, ss6 = scattering_from_albedo(by_type[6], 1.0)
    assert np.all(sa6 > sa2) and np.all(ss6 < ss2)                      # Figure 14's trend


def test_men_have_rougher_beard_regions_and_draws_are_seeded():
    pop = draw_population(seed=3)
    m_beard = np.mean([p.region_ts[10][1] for p in pop if p.gender == "M"])
    f_beard = np.mean([p.region_ts[10][1] for p in pop if p.gender == "F"])
    assert m_beard > f_beard
    assert population_truth_json(pop, 3) == population_truth_json(draw_population(seed=3), 3)
    assert population_truth_json(pop, 3) != population_truth_json(draw_population(seed=4), 3)
