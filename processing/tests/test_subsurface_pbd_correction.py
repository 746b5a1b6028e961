"""PBD with the Monte Carlo correction table (skin_model.subsurface.pbd_correction).

The table's agreement with the Monte Carlo and the fits on held-out Monte
Carlo profiles are tested where the Monte Carlo lives
(simulators/tests/test_photon_correction.py); here: the model's algebra.
"""

import numpy as np
import pytest

from skin_model.subsurface import beam_diffusion_rd, corrected_pbd_rd, fit_profile
from skin_model.subsurface.pbd_correction import load_correction_table, log_correction

TABLE = load_correction_table()


def test_table_is_for_skin_and_not_the_simulators_seed():
    # the simulated head and the held-out profiles are Monte Carlo seed 0
    assert TABLE.g == 0.9 and TABLE.eta == 1.38 and TABLE.seed != 0
    assert np.all(np.diff(TABLE.s) > 0) and np.all(np.diff(TABLE.log_x) > 0)
    assert np.all(np.isfinite(TABLE.log_q))
    # a correction, not a new model: within a factor 2 of PBD everywhere it was measured
    measured = np.isfinite(TABLE.rel_std)
    assert np.all(np.abs(TABLE.log_q[measured]) < np.log(2.0))


def test_scaling_of_a_homogeneous_medium():
    # every coefficient times k: R_k(r) = k^2 R(k r), exactly (both PBD and the unit-scale table)
    r = np.linspace(0.5, 8.0, 16)
    sa, ssp, k = 0.013, 1.09, 1.7
    a = corrected_pbd_rd(r / k, k * sa, k * ssp)
    b = k * k * corrected_pbd_rd(r, sa, ssp)
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_bilinear_table_hits_its_nodes_and_holds_its_edges():
    i, j = 3, 20
    alpha = 1.0 - TABLE.s[i] ** 2 / 3.0
    x = np.exp(TABLE.log_x[j])
    assert log_correction(alpha, x, TABLE) == pytest.approx(TABLE.log_q[i, j], abs=1e-12)
    mid = log_correction(alpha, np.exp(0.5 * (TABLE.log_x[j] + TABLE.log_x[j + 1])), TABLE)
    assert mid == pytest.approx(0.5 * (TABLE.log_q[i, j] + TABLE.log_q[i, j + 1]), abs=1e-12)
    # beyond the grid: the edge's value
    assert log_correction(0.9999, 1e4, TABLE) == pytest.approx(TABLE.log_q[0, -1], abs=1e-12)


def test_model_is_pbd_times_the_correction_and_broadcasts():
    r = np.array([1.0, 2.0, 4.0])[:, None]
    sa, ssp = np.array([0.02, 0.2]), np.array([1.0, 2.0])
    out = corrected_pbd_rd(r, sa, ssp)
    assert out.shape == (3, 2)
    st = sa + ssp
    ref = beam_diffusion_rd(r, sa, ssp) * np.exp(log_correction(ssp / st, r * st, TABLE))
    np.testing.assert_allclose(out, ref, rtol=1e-12)


def test_another_index_is_refused_with_the_way_out():
    with pytest.raises(ValueError, match="eta = 1.38.*model='pbd'"):
        corrected_pbd_rd(2.0, 0.02, 1.0, eta=1.4)


def test_fit_recovers_its_own_model():
    # noise-free profile of the model itself, fibers 1-8 mm: sigma_tr back to 1e-4
    r = np.linspace(1.0, 8.0, 28)
    for sa, ssp in ((0.013, 1.09), (0.17, 0.88), (0.48, 1.01)):
        f = fit_profile(r, corrected_pbd_rd(r, sa, ssp), model="pbd_mc", r_min_mm=1.0)
        true = np.sqrt(3 * sa * (sa + ssp))
        assert f and abs(f.sigma_tr / true - 1) < 1e-4, (sa, ssp, f.sigma_tr, true)
