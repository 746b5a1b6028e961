"""Population statistics (Weyrich 2006, Sec. 7) against closed forms and other methods."""

import numpy as np
import pytest

from skin_model.stats.cca import bootstrap_first, canonical_correlation, direct_correlations
from skin_model.stats.ellipses import pca_ellipse
from skin_model.stats.tables import sigma_tr_average, sigma_tr_table, skin_type_table


def _latent(n, noise, rng):
    """x and y sets sharing one latent variable: corr(x0, y0) = 1 / (1 + noise^2)."""
    z = rng.standard_normal(n)
    x = np.column_stack([z + noise * rng.standard_normal(n), rng.standard_normal((n, 3))])
    y = np.column_stack([z + noise * rng.standard_normal(n), rng.standard_normal(n)])
    return x, y


def test_the_first_canonical_correlation_is_the_latent_correlation():
    x, y = _latent(20_000, 0.5, np.random.default_rng(1))
    r = canonical_correlation(x, y)
    # Population value 1 / 1.25 = 0.8; sampling error ~(1 - 0.64) / sqrt(2e4) ~ 0.003.
    assert r.correlations[0] == pytest.approx(0.8, abs=0.01)
    assert r.correlations[1] < 0.05
    # The variates have unit variance and the stated correlation.
    assert np.std(r.x_scores[:, 0], ddof=1) == pytest.approx(1.0, abs=1e-9)
    assert np.corrcoef(r.x_scores[:, 0], r.y_scores[:, 0])[0, 1] == pytest.approx(
        r.correlations[0], abs=1e-9)


def test_cca_agrees_with_the_eigenvalue_formula_and_direct_with_regression():
    rng = np.random.default_rng(2)
    x, y = _latent(300, 1.0, rng)
    y = np.column_stack([y, 0.3 * x[:, 1] + rng.standard_normal(300)])
    xc, yc = x - x.mean(0), y - y.mean(0)
    sxx, syy, sxy = xc.T @ xc, yc.T @ yc, xc.T @ yc
    m = np.linalg.solve(sxx, sxy) @ np.linalg.solve(syy, sxy.T)     # Hotelling 1936
    rho = np.sqrt(np.sort(np.linalg.eigvals(m).real)[::-1][:3])
    np.testing.assert_allclose(canonical_correlation(x, y).correlations, rho, atol=1e-9)
    for j in range(y.shape[1]):
        beta, *_ = np.linalg.lstsq(np.column_stack([np.ones(300), x]), y[:, j], rcond=None)
        fit = np.column_stack([np.ones(300), x]) @ beta
        r2 = 1 - np.sum((y[:, j] - fit) ** 2) / np.sum(yc[:, j] ** 2)
        assert direct_correlations(x, y)[j] == pytest.approx(np.sqrt(r2), abs=1e-9)


def test_dependent_and_constant_columns_are_dropped_not_divided_by():
    rng = np.random.default_rng(3)
    x, y = _latent(200, 0.5, rng)
    x = np.column_stack([x, 2 * x[:, 0], np.ones(200)])
    r = canonical_correlation(x, y)
    assert np.all(np.isfinite(r.correlations)) and r.correlations[0] < 1.0
    with pytest.raises(ValueError, match="no varying column"):
        canonical_correlation(x, np.ones((200, 2)))
    with pytest.raises(ValueError, match="finite"):
        canonical_correlation(np.full((5, 2), np.nan), np.ones((5, 1)))


def test_the_bootstrap_interval_holds_the_population_value():
    x, y = _latent(149, 0.6, np.random.default_rng(4))        # the paper's subject count
    est, lo, hi = bootstrap_first(x, y, n_boot=300, rng=np.random.default_rng(5))
    assert lo < est < hi
    assert lo < 1 / (1 + 0.36) < hi + 0.05      # the small-sample bias is upwards


def test_pca_ellipse_recovers_the_axes_of_a_rotated_gaussian():
    rng = np.random.default_rng(6)
    angle = np.deg2rad(30)
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    pts = (rng.standard_normal((50_000, 2)) * [0.02, 0.005]) @ rot.T + [0.15, 0.3]
    e = pca_ellipse(pts)
    np.testing.assert_allclose(e.mean, [0.15, 0.3], atol=3e-4)
    np.testing.assert_allclose(np.sqrt(e.variances), [0.02, 0.005], rtol=0.02)
    assert abs(abs(e.axes[:, 0] @ rot[:, 0]) - 1) < 1e-3
    assert e.outline().shape == (64, 2)


def test_table_one_and_two_from_subject_records():
    per = [{"forehead": [0.5, 1.0, 1.5], "cheek": [0.6, 1.0, 1.6], "neck": [0.7, 1.2, 1.9]},
           {"forehead": [0.7, 1.0, 1.7], "cheek": [0.4, 1.0, 1.4]}]
    t = sigma_tr_table(per)
    assert t["forehead"]["mean"] == pytest.approx([0.6, 1.0, 1.6])
    assert t["forehead"]["var"] == pytest.approx([0.02, 0.0, 0.02])
    assert t["neck"]["n"] == 1 and np.isnan(t["neck"]["var"][0])
    np.testing.assert_allclose(sigma_tr_average(per), [0.55, 1.0, 1.55])   # neck ignored
    counts = skin_type_table([{"skin_type": 1, "gender": "F"}, {"skin_type": 4, "gender": "M"}])
    assert counts[2] == {"M": 0, "F": 1} and counts[4] == {"M": 1, "F": 0}
    with pytest.raises(ValueError, match="Fitzpatrick"):
        skin_type_table([{"skin_type": 7, "gender": "M", "subject": "S0001"}])
