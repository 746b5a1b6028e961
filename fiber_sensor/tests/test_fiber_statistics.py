"""Table 1 statistics against hand-computed values."""

import numpy as np
import pytest

from fiber_sensor import SiteRecord, sigma_tr_average, translucency_table


def _records():
    # Two subjects; "chin" is the neck site of the paper.
    return [
        SiteRecord("a", "forehead", np.array([0.5, 1.0, 1.5])),
        SiteRecord("b", "forehead", np.array([0.7, 1.2, 1.3])),
        SiteRecord("a", "cheek", np.array([0.6, 0.9, 1.6])),
        SiteRecord("b", "cheek", np.array([0.4, 1.1, np.nan])),  # a failed blue fit
        SiteRecord("a", "chin", np.array([0.8, 1.4, 2.0])),
        SiteRecord("b", "neck", np.array([1.0, 1.0, 1.8])),
    ]


def test_table1_means_and_variances_by_hand():
    t = translucency_table(_records())
    np.testing.assert_allclose(t.mean["forehead"], [0.6, 1.1, 1.4])
    np.testing.assert_allclose(t.var["forehead"], [0.02, 0.02, 0.02])  # ((0.1)^2 * 2) / 1
    np.testing.assert_allclose(t.mean["cheek"][:2], [0.5, 1.0])
    assert t.mean["cheek"][2] == pytest.approx(1.6) and np.isnan(t.var["cheek"][2])
    assert list(t.n["cheek"]) == [2, 2, 1] and list(t.n_missing["cheek"]) == [0, 0, 1]
    np.testing.assert_allclose(t.mean["neck"], [0.9, 1.2, 1.9])
    np.testing.assert_allclose(t.var["neck"], [0.02, 0.08, 0.02])
    pop = translucency_table(_records(), ddof=0)
    np.testing.assert_allclose(pop.var["forehead"], [0.01, 0.01, 0.01])
    assert "forehead mean" in t.markdown()


def test_sigma_tr_avg_pools_forehead_and_cheek_ignoring_neck():
    np.testing.assert_allclose(sigma_tr_average(_records()),
                               [(0.5 + 0.7 + 0.6 + 0.4) / 4, (1.0 + 1.2 + 0.9 + 1.1) / 4,
                                (1.5 + 1.3 + 1.6) / 3])
    # The paper's own Table 1 means give its sigma_tr_avg (equal counts per site).
    cheek, forehead = [0.5572, 0.9751, 1.5494], [0.5443, 0.9831, 1.5499]
    recs = [SiteRecord("x", "cheek", np.array(cheek)), SiteRecord("x", "forehead", np.array(forehead))]
    np.testing.assert_allclose(sigma_tr_average(recs), [0.5508, 0.9791, 1.5497], atol=6e-5)


def test_unknown_site_is_an_error():
    with pytest.raises(ValueError, match="unknown site"):
        translucency_table([SiteRecord("a", "lips", np.ones(3))])
