"""Section 7's analysis over database records with a known generating structure."""

import numpy as np
import pytest

from skin_model.stats.analysis import analyse, regional_matrix
from skin_model.stats.database import SubjectRecord


def _records(n, sigma, rng):
    """Ten regions; rho_s rises by 0.02 per skin type step, m is unrelated to anything."""
    out = []
    for i in range(n):
        st = int(rng.integers(2, 7))
        regions, samples = {}, {}
        for reg in range(1, 11):
            rho = 0.1 + 0.02 * (st - 3) + sigma * rng.standard_normal()
            m = 0.3 + 0.03 * rng.standard_normal()
            regions[str(reg)] = {"rho_s": {"median": rho, "iqr": 0.0, "n": 100},
                                 "m": {"median": m, "iqr": 0.0, "n": 100}}
            samples[str(reg)] = [[rho, m]]
        out.append(SubjectRecord(
            subject=f"S{i:04d}", age_years=float(rng.uniform(18, 70)), gender="MF"[i % 2],
            skin_type=st, regions=regions, samples=samples, sigma_a=[0.03, 0.1, 0.2],
            sigma_s_prime=[1.1, 1.0, 0.9], sigma_tr=[0.55, 0.98, 1.55],
            sigma_tr_sites={"forehead": list(0.55 + 0.05 * rng.standard_normal(3)),
                            "cheek": list(0.56 + 0.05 * rng.standard_normal(3))}))
    return out


def test_the_cca_finds_skin_type_with_the_closed_form_correlation():
    sigma = 0.03
    recs = _records(3000, sigma, np.random.default_rng(1))
    res = analyse(recs, n_boot=50)
    # Only skin type drives X, through the mean of the ten rho_s: R^2 = v b^2 / (v b^2 + s^2/10)
    # with v = var(uniform 2..6) = 2, b = 0.02.  With 3000 subjects and 20 parameters the
    # upward small-sample bias of R^2 is ~(1 - R^2) 20 / 3000 ~ 0.002.
    v, b = 2.0, 0.02
    r = np.sqrt(v * b * b / (v * b * b + sigma ** 2 / 10))
    cca = res["fig16_cca"]
    assert cca["principal"][0] == pytest.approx(r, abs=0.01)
    assert cca["direct"]["skin_type"] == pytest.approx(r, abs=0.01)
    assert cca["direct"]["gender"] < 0.1 and cca["direct"]["age_years"] < 0.1
    lo, hi = cca["first_interval_95"]
    assert lo < cca["principal"][0] < hi
    assert set(res["fig15_ellipses"]) == {str(k) for k in range(1, 11)}
    assert res["table2_skin_types"][4]["M"] + res["table2_skin_types"][4]["F"] > 0


def test_subjects_without_a_region_or_a_demographic_are_left_out_and_counted():
    recs = _records(20, 0.03, np.random.default_rng(2))
    recs[0].regions.pop("3")
    recs[1].age_years = None
    x, y, who, regions = regional_matrix(recs)
    assert x.shape == (18, 20) and y.shape == (18, 3) and "S0000" not in who
    assert analyse(recs, n_boot=20)["fig16_cca"]["excluded"] == 2
