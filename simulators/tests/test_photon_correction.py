"""The fitter's Monte Carlo correction of PBD (dome_sim.photon.correction_table), on held-out profiles.

The committed table (skin_model/subsurface/data/pbd_mc_correction_g09.npz)
is checked against a fresh Monte Carlo of its cheapest albedo with another
seed, and the corrected model's fits against Jensen's six skin channels of
dome_sim.photon.skin_table: Monte Carlo seed 0 at physical scale, a run the
table (its own seed, unit scale, other albedos) shares no sample with.
"""

import numpy as np
import pytest

from dome_sim.photon.correction_table import S_NODES, correction_row
from dome_sim.photon.skin_table import load_skin_profiles
from skin_model.subsurface import fit_profile, sigma_tr
from skin_model.subsurface.pbd_correction import load_correction_table

TABLE = load_correction_table()
PROFILES = load_skin_profiles()
FIBERS = (PROFILES.r_mm >= 1.0) & (PROFILES.r_mm <= 8.0)


def test_table_is_this_generator_at_its_own_seed():
    from dome_sim.photon.correction_table import SEED
    assert TABLE.seed == SEED != PROFILES.seed and tuple(TABLE.s) == S_NODES


def test_table_is_the_monte_carlo(tmp_path):
    # The cheapest albedo (alpha' = 0.44, ~100 events per photon) traced afresh with another
    # seed and 100 k photons: the smoothed log Q in every group measured to 8 % by both agrees
    # within 3 combined standard errors of the raw groups (relative errors of Q add in
    # quadrature; the smoothing only lowers them, so 3 is not tight).
    i = len(S_NODES) - 1
    log_q, rel = correction_row(S_NODES[i], 100_000, seed=3, cache_dir=tmp_path)
    both = (rel < 0.08) & (TABLE.rel_std[i] < 0.08)
    assert both.sum() >= 15
    se = np.hypot(rel[both], TABLE.rel_std[i][both])
    assert np.all(np.abs(log_q[both] - TABLE.log_q[i][both]) < 3 * se)


@pytest.mark.parametrize("k", range(6))
def test_corrected_pbd_within_5_percent_on_every_jensen_channel(k):
    # The bar.  The Monte Carlo's own noise on this fitted sigma_tr is 0.3-0.7 %
    # (parametric bootstrap and two more seeds, docs/subsurface.md), the table's noise of
    # the same order, so 5 % is the bar with several noise widths to spare.
    p = PROFILES
    f = fit_profile(p.r_mm[FIBERS], p.rd_mm2[k, FIBERS], model="pbd_mc", eta=p.eta,
                    sigma=p.rd_std_mm2[k, FIBERS], r_min_mm=1.0)
    bias = f.sigma_tr / sigma_tr(p.sigma_a[k], p.sigma_s_prime[k]) - 1
    assert f and abs(bias) < 0.05, (p.names[k], bias)


def test_corrected_pbd_beats_pbd_at_low_absorption():
    for name in ("skin1-r", "skin2-r"):
        k = PROFILES.names.index(name)
        t = sigma_tr(PROFILES.sigma_a[k], PROFILES.sigma_s_prime[k])
        bias = {m: fit_profile(PROFILES.r_mm[FIBERS], PROFILES.rd_mm2[k, FIBERS], model=m, eta=PROFILES.eta,
                               sigma=PROFILES.rd_std_mm2[k, FIBERS], r_min_mm=1.0).sigma_tr / t - 1
                for m in ("pbd", "pbd_mc")}
        assert abs(bias["pbd_mc"]) < 0.5 * abs(bias["pbd"]), (name, bias)
